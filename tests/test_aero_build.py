"""`analysis.jobs.aero.build_database` on simulated flights at three conditions: flight
derivatives within 2 reported SE of the simulator's truth, the prediction where no flight data
reach, versions with the runs used, and refusals and exclusions."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.jobs.aero import accepted_estimates, build_database, load_database
from ftdb.catalog import Catalog, RequestError
from ftdb.reviews import add_review
from tests.aero_data import AIRCRAFT, aero_set, catalog_copy, truth_clean

#: Derivatives the set's maneuvers identify without a structural bias of the estimation model
#: (the short-period model leaves CLq out and fixes Cmadot at the prediction, which moves CL0,
#: CLde and Cmq; see docs/aero.md "Accuracy"): held to the done-when test, 2 reported SE.
IDENTIFIED = ("CYr", "CYdr", "Clb", "Clp", "Clr", "Cldr", "Cnr", "Cndr")


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory):
    st = aero_set(tmp_path_factory.mktemp("aero-set"))
    url, data = catalog_copy(st, tmp_path_factory.mktemp("aero-build"))
    cat = Catalog.open(url=url, data=data)
    summary = build_database(cat, AIRCRAFT)
    yield st, cat, summary
    cat.close()


def test_three_conditions_and_the_runs_used(built) -> None:
    st, cat, summary = built
    frame, _ = accepted_estimates(cat, AIRCRAFT, "clean")
    conditions = frame[["mach", "alpha"]].round(3).drop_duplicates()
    assert len(conditions) >= 3
    assert sorted(summary["runs"]) == sorted(st.runs)
    assert summary["version"] == 1 and summary["configuration"] == "clean"


def test_identified_derivatives_within_two_se_of_truth(built) -> None:
    st, cat, _ = built
    _, tables = load_database(cat, AIRCRAFT)
    truth = truth_clean(st)
    z_all = {}
    for name in IDENTIFIED:
        c = tables.coefficients[name]
        reached = c.n_points > 0
        assert reached.any(), name
        z = (c.value[reached] - truth[name]) / c.std_error[reached]
        z_all[name] = float(np.max(np.abs(z)))
    assert all(v <= 2.0 for v in z_all.values()), z_all


def test_without_flight_data_the_table_is_the_prediction(built) -> None:
    _, cat, _ = built
    _, tables = load_database(cat, AIRCRAFT)
    with cat.session() as s:
        predicted = cat.aircraft(s, AIRCRAFT).predicted
    for name in ("CLq", "Cmadot", "CYp", "Clda"):  # no accepted estimate of these
        c = tables.coefficients[name]
        assert np.all(c.value == predicted[name]) and np.all(c.n_points == 0), name
    cma = tables.coefficients["Cma"]
    empty = cma.n_points == 0
    assert empty.any() and (~empty).any()
    assert np.all(cma.value[empty] == predicted["Cma"])
    assert np.all(cma.std_error[empty] == pytest.approx(0.2 * abs(predicted["Cma"])))
    # with data the node is the inverse-variance mean of flight and prior
    j = np.argwhere(~empty)[0]
    j = tuple(j)
    wf, wp = cma.flight_se[j] ** -2, cma.prior_se**-2
    assert cma.value[j] == pytest.approx((wf * cma.flight[j] + wp * cma.prior) / (wf + wp))


def test_refusals(built) -> None:
    _, cat, _ = built
    with pytest.raises(RequestError, match="axes"):
        build_database(cat, AIRCRAFT, axes=("alpha", "CL"))
    with pytest.raises(RequestError, match="no configuration 'cruise'"):
        build_database(cat, AIRCRAFT, configuration="cruise")
    with pytest.raises(RequestError, match="breakpoints"):
        build_database(cat, AIRCRAFT, configuration="landing")


def test_rejected_and_new_versions(built) -> None:
    st, cat, _ = built
    frame, _ = accepted_estimates(cat, AIRCRAFT, "clean")
    row = frame[frame["parameter"] == "Cma"].iloc[0]
    with cat.session() as s:
        cat.get_user(s, "aero-reviewer", role="reviewer")
    add_review(cat, int(row["run_id"]), "rejected", "vane glitch",
               estimate_id=int(row["estimate_id"]), user="aero-reviewer")  # fmt: skip
    summary = build_database(cat, AIRCRAFT)
    assert summary["version"] == 2
    assert any("Cma: estimate rejected" in n for n in summary["notes"])
    _, tables = load_database(cat, AIRCRAFT)
    used = [p for p in tables.points if p["parameter"] == "Cma"]
    assert int(row["estimate_id"]) not in {p["estimate_id"] for p in used}
    _, first = load_database(cat, AIRCRAFT, version=1)
    assert len([p for p in first.points if p["parameter"] == "Cma"]) == len(used) + 1
    # the prediction-only database of an unflown configuration, with explicit breakpoints
    landing = build_database(cat, AIRCRAFT, configuration="landing",
                             breakpoints={"alpha": [0.0, 0.1], "mach": [0.1, 0.2]})  # fmt: skip
    assert landing["status"] == "warn" and landing["runs"] == []
    assert any("is the prediction" in w for w in landing["warnings"])
