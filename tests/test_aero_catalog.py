"""Aero databases on the backend under test (SQLite or PostgreSQL): the sample catalog's
accepted runs give a stored, versioned database with its runs; an incomplete prediction is
warned and tabulated from flight only; JSON round trip; the validation is kept."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.jobs.aero import build_database, list_databases, load_database, store_validation
from app.dashboard import sample
from ftdb.catalog import Catalog, RequestError
from ftdb.models import AeroDatabase, AeroDatabaseRun, Review
from ftdb.sim.aircraft import AERO_TERMS


def test_build_store_and_reload(db_url: str, tmp_path) -> None:
    cat = Catalog.open(url=db_url, data=(tmp_path / "store").as_posix())
    cat.init()
    ids = sample.fill(cat, n_flights=1, n_maneuvers=30, n_runs=6, record_duration=60.0)
    with cat.session() as s:
        accepted = {r.run_id for r in s.query(Review).filter(Review.verdict == "accepted")}
    res = build_database(cat, sample.AIRCRAFT["name"])
    assert set(res["runs"]) and set(res["runs"]) <= accepted
    assert res["status"] == "warn"
    assert any("CLq: no prediction" in w for w in res["warnings"])
    again = build_database(cat, sample.AIRCRAFT["name"])
    assert again["version"] == res["version"] + 1
    summary, tables = load_database(cat, sample.AIRCRAFT["name"], version=res["version"])
    assert set(tables.coefficients) == set(AERO_TERMS)
    clq = tables.coefficients["CLq"]
    assert clq.prior_source == "none" and math.isnan(clq.prior_se) and np.all(clq.value == 0)
    cma = tables.coefficients["Cma"]
    assert cma.prior == sample.AIRCRAFT["predicted"]["Cma"]
    assert (cma.n_points > 0).any() and np.isfinite(cma.std_error).all()
    store_validation(cat, summary["id"], {"maneuvers": [1], "summary": {"updated_mean": 0.1}})
    rows = list_databases(cat, sample.AIRCRAFT["name"])
    assert [r["version"] for r in rows] == [again["version"], res["version"]]
    assert rows[1]["validation"]["maneuvers"] == [1]
    with cat.session() as s:
        n_links = s.query(AeroDatabaseRun).count()
        assert n_links == len(res["runs"]) + len(again["runs"])
        assert s.query(AeroDatabase).count() == 2
    with pytest.raises(RequestError, match="breakpoints"):  # no accepted run in landing
        build_database(cat, sample.AIRCRAFT["name"], configuration="landing")
    # a prior SE from the aircraft file; a bad one is refused naming the key
    from ftdb.models.aircraft import Aircraft

    with cat.session() as s:
        ac = s.query(Aircraft).one()
        ac.predicted = {**ac.predicted, "uncertainty": {"Cma": 0.01}}
    third = build_database(cat, sample.AIRCRAFT["name"])
    _, t3 = load_database(cat, sample.AIRCRAFT["name"], version=third["version"])
    assert t3.coefficients["Cma"].prior_source == "aircraft file"
    assert t3.coefficients["Cma"].prior_se == 0.01
    assert t3.coefficients["Cmq"].prior_source == "default fraction"
    with cat.session() as s:
        ac = s.query(Aircraft).one()
        ac.predicted = {**ac.predicted, "uncertainty": {"Cma": "big"}}
    with pytest.raises(RequestError, match=r"\[predicted.uncertainty\] Cma = 'big'"):
        build_database(cat, sample.AIRCRAFT["name"])
    assert ids.aircraft_id
    cat.close()


def test_lateral_constant_terms_stay_at_the_prediction(db_url: str, tmp_path) -> None:
    """An accepted run's Cl0 (what a filter-error lateral run fits: Clda times the aileron
    sensor's bias) is not tabulated: the table is the prediction, and the build says why."""
    cat = Catalog.open(url=db_url, data=(tmp_path / "store").as_posix())
    cat.init()
    sample.fill(cat, n_flights=1, n_maneuvers=30, n_runs=6, record_duration=60.0)
    from ftdb.models import AnalysisRun, Estimate

    with cat.session() as s:
        rid = next(r.run_id for r in s.query(Review).filter(Review.verdict == "accepted",
                                                           Review.estimate_id.is_(None))
                   if s.get(AnalysisRun, r.run_id).kind == "derivatives")  # fmt: skip
        s.add(Estimate(run_id=rid, parameter="Cl0", value=-3.5e-4, std_error=1e-5, unit="1"))
    res = build_database(cat, sample.AIRCRAFT["name"])
    assert any(f"run {rid} Cl0: a lateral constant term" in n for n in res["notes"])
    _, tables = load_database(cat, sample.AIRCRAFT["name"], version=res["version"])
    cl0 = tables.coefficients["Cl0"]
    assert np.all(cl0.n_points == 0) and np.all(cl0.value == sample.AIRCRAFT["predicted"].get(
        "Cl0", 0.0))  # fmt: skip
