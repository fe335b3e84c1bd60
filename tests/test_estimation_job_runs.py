"""Derivatives job features: stepwise regression, stored time histories, validation, user and
linear models, configurable outputs, corrections recorded, and the CLI flags. Truth: ftdb.sim
6-DOF (ftdb-light clean, 1500 m, 60 m/s) short-period maneuvers with seeded sensor noise."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.estimation import EstimationError, linear_model, register_model  # noqa: E402
from analysis.estimation import available_models as registered  # noqa: E402
from analysis.estimation.fit_quality import fit_quality  # noqa: E402
from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.models import AnalysisRun  # noqa: E402
from ftdb.runs import run_summary  # noqa: E402
from tests import estimation_user_model as user_model  # noqa: E402
from tests.catalog_fill import add_maneuver_record  # noqa: E402
from tests.test_estimation_job import (  # noqa: E402
    UNITS,
    _cli,
    _definition,
    noisy_short_period,
    short_period_fixed,
)


@pytest.fixture
def three(catalog):
    """Three short-period maneuvers (different multistep widths); returns the catalog and the
    aircraft truth (aero, trim, geometry)."""
    catalog.add_aircraft(_definition())
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    for i in range(3):
        t, ch = noisy_short_period(ac, tp, t0=2.0, dt=0.45 + 0.1 * i, duration=15.0, seed=i,
                                   noise_seed=10 + i)  # fmt: skip
        add_maneuver_record(catalog, "ftdb-light", f"S{i}", t, ch, UNITS, "short_period")
    return catalog, ac, tp


def _frame(catalog, run_id):
    from app.dashboard import queries

    with catalog.session() as s:
        path = s.get(AnalysisRun, run_id).store_path
    assert path
    return queries.run_series(catalog, path)


def test_store_holds_measured_model_residual_and_validation(three):
    catalog, ac, _ = three
    aero = ac.aero_for("clean")
    fixed = short_period_fixed(aero)
    res = run_derivatives(catalog, [1, 2], validate="3", fixed=fixed)
    df = _frame(catalog, res.run_id)
    assert sorted(df["maneuver_id"].unique()) == [1.0, 2.0, 3.0]
    assert set(df.loc[df["validation"] == 1, "maneuver_id"]) == {3.0}
    for out in ("alpha", "q", "az"):
        np.testing.assert_allclose(df[f"{out}_residual"], df[out] - df[f"{out}_model"])
    # the stored histories are the ones the fit quality was computed from
    for mid, key, fit in ((1, "maneuver 1", res.fit), (3, "maneuver 3", res.validation)):
        g = df[df["maneuver_id"] == mid]
        q = fit_quality(g[["alpha", "q"]].to_numpy(), g[["alpha_model", "q_model"]].to_numpy())
        assert q.tic[0] == pytest.approx(fit[key]["tic"]["alpha"], rel=1e-9)
        assert q.tic[1] == pytest.approx(fit[key]["tic"]["q"], rel=1e-9)
    # a held-out maneuver of the same aircraft is predicted well (noise 0.1 deg on ~1 deg)
    assert res.validation["maneuver 3"]["tic"]["alpha"] < 0.1
    assert res.validation["maneuver 3"]["r_squared"]["q"] > 0.95
    summary = run_summary(catalog, res.run_id)
    assert summary["result"]["validation"] == res.validation
    assert [v["maneuver_id"] for v in summary["parameters"]["validation"]] == [3]
    assert [i["maneuver_id"] for i in summary["inputs"]] == [1, 2]  # held out: not an input
    # what the dashboard's estimates view plots: one frame per maneuver, measured/model pairs
    from app.dashboard import queries

    parts = queries.split_run_series(df)
    assert list(parts) == ["maneuver 1", "maneuver 2", "maneuver 3 (validation)"]
    t, pairs = queries.series_pairs(parts["maneuver 2"])
    assert {p["output"] for p in pairs} == {"alpha", "q", "az"}
    assert t[0] == 0.0 and len(t) == len(parts["maneuver 2"])
    with pytest.raises(EstimationError, match="both estimated and validated"):
        run_derivatives(catalog, [1, 2], validate=[2])


def test_stepwise_selects_terms_and_stores_pse(three):
    catalog, ac, _ = three
    aero = ac.aero_for("clean")
    res = run_derivatives(catalog, [1, 2, 3], method="swr")
    cm = res.stepwise["Cm"]
    assert cm["bias"] == "Cm0" and cm["selected"][0] == "Cm0"
    assert {"Cma", "Cmq", "Cmde"} <= set(cm["selected"])
    assert cm["pse"] > 0 and 0.9 < cm["r_squared"] <= 1 and cm["f"] > 100
    assert [h["action"] for h in cm["history"]].count("enter") >= 3
    # PSE falls with every entry (K&M 5.4)
    pses = [h["pse"] for h in cm["history"] if h["action"] == "enter"]
    assert all(b < a for a, b in zip(pses, pses[1:], strict=False))
    # Cmde to 5 %; Cmq is effective (absorbs Cmadot, no alpha-dot term in the candidates)
    assert res.estimates["Cmde"] == pytest.approx(aero.Cmde, rel=0.05)
    assert res.estimates["Cmq"] == pytest.approx(aero.Cmq + aero.Cmadot, rel=0.1)
    excluded = set(res.stepwise["CL"]["excluded"]) | set(cm["excluded"])
    assert not excluded & set(res.estimates)  # terms that did not enter are not estimates
    summary = run_summary(catalog, res.run_id)
    assert summary["method"] == "swr" and summary["parameters"]["f_in"] == 4.0
    assert summary["result"]["fit"]["Cm"]["pse"]["Cm"] == pytest.approx(cm["pse"])
    df = _frame(catalog, res.run_id)
    assert {"Cm", "Cm_model", "CL", "CL_model"} <= set(df.columns)


def test_user_model_registered_in_a_test_module_runs_through_the_job(three):
    catalog, ac, tp = three
    assert user_model.NAME in registered()
    aero, cfg = ac.aero_for("clean"), ac.config("clean")
    res = run_derivatives(catalog, [1, 2], model=user_model.NAME, validate=[3])
    # truth: dimensional derivatives at trim; Ma, Mq effective (Cmadot absorbed)
    k = tp.qbar * ac.s * ac.cbar / cfg.iy
    h = ac.cbar / (2 * tp.vtas)
    za = -tp.qbar * ac.s * aero.CLa / (cfg.mass * tp.vtas)
    mad = k * aero.Cmadot * h
    assert res.estimates["Mde"] == pytest.approx(k * aero.Cmde, rel=0.08)
    assert res.estimates["Ma"] == pytest.approx(k * aero.Cma + mad * za, rel=0.08)
    assert res.estimates["Mq"] == pytest.approx(k * aero.Cmq * h + mad, rel=0.08)
    assert res.validation["maneuver 3"]["tic"]["alpha"] < 0.1
    assert res.modes == {}  # no nondimensional CLa: not rated
    est = {e["parameter"]: e["unit"] for e in run_summary(catalog, res.run_id)["estimates"]}
    assert est["Ma"] == "1/s^2"
    with pytest.raises(EstimationError, match="fixed outputs"):
        run_derivatives(catalog, [1], model=user_model.NAME, outputs=["alpha"])


def test_linear_state_space_model_and_configurable_outputs(three):
    catalog, ac, tp = three
    name = "test_linear_sp"
    if name not in registered():
        m = linear_model(name, states=("alpha", "q"), inputs=("de", "one"),
                         A=[["Za", 1.0], ["Ma", "Mq"]], B=[["Zde", "Z0"], ["Mde", "M0"]],
                         values={"Za": -1.0, "Ma": -5.0, "Mq": -2.0, "Mde": -10.0})  # fmt: skip
        m = dataclasses.replace(m, inputs=("de",), optional_inputs={"one": 1.0})  # trim offsets
        register_model(name, factory=lambda **kw: m)
    aero, cfg = ac.aero_for("clean"), ac.config("clean")
    res = run_derivatives(catalog, [1, 2], model=name)
    k = tp.qbar * ac.s * ac.cbar / cfg.iy
    assert res.estimates["Mde"] == pytest.approx(k * aero.Cmde, rel=0.08)
    sp = run_derivatives(catalog, [1, 2], outputs=["alpha", "q"], bias_free=["q"])
    assert run_summary(catalog, sp.run_id)["parameters"]["outputs"] == ["alpha", "q"]
    assert set(sp.fit["maneuver 1"]["tic"]) == {"alpha", "q"}
    with pytest.raises(EstimationError, match="model must be one of"):
        run_derivatives(catalog, [1], model="no_such_model")


def test_corrections_recorded_and_raw(three):
    catalog, *_ = three
    for use in (True, False):
        res = run_derivatives(catalog, [1], method="ee", use_compatibility=use)
        p = run_summary(catalog, res.run_id)["parameters"]
        assert p["corrected"] is use
        assert p["corrections_by_maneuver"] == {"1": {}}  # no compatibility check stored


def test_cli_swr_validate_raw_outputs(three, capsys):
    code, out, err = _cli(capsys, "analyze", "derivatives", "-m", "1,2", "--method", "swr",
                          "--validate", "3", "--raw", "--outputs", "alpha,q", "--json")  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    assert data["method"] == "swr" and "Cm" in data["stepwise"]
    assert set(data["validation"]["maneuver 3"]["tic"]) == {"alpha", "q"}
    assert data["store_path"]
    code, out, err = _cli(capsys, "analyze", "derivatives", "-m", "1", "--no-compat",
                          "--model", user_model.NAME, "--plugin",
                          "tests.estimation_user_model")  # fmt: skip
    assert code == 0, err
    assert "Mde" in out
    code, _, err = _cli(capsys, "analyze", "derivatives", "-m", "1", "--model", "nope")
    assert code == 2 and "model must be one of" in err


def test_dashboard_shows_a_real_runs_fit(three):
    pytest.importorskip("streamlit")
    from streamlit.testing.v1 import AppTest

    catalog, *_ = three
    res = run_derivatives(catalog, [1, 2], validate=[3])
    at = AppTest.from_string(
        "from app.dashboard.views.estimates import render\nrender()", default_timeout=60
    ).run()
    assert not at.exception and not at.error, [e.value for e in [*at.exception, *at.error]]
    box = at.selectbox(key=f"es_series_man_{res.run_id}")
    assert box.options == ["maneuver 1", "maneuver 2", "maneuver 3 (validation)"]
    box.set_value("maneuver 3 (validation)").run()
    assert not at.exception
    spec = json.loads(at.get("plotly_chart")[-1].proto.spec)
    names = [tr.get("name") for tr in spec["data"]]
    assert names.count("measured") == 3 and names.count("model") == 3  # alpha, q, az
    assert any("Held-out maneuver" in c.value for c in at.caption)
