"""Batch derivatives job (analysis.jobs.batch, `ftdb analyze batch`): one run per maneuver in
Dask worker processes writing to the catalog (SQLite and PostgreSQL), a bad maneuver recorded as
a failed run without stopping the batch, a killed worker losing only its maneuver. Truth:
ftdb.sim 6-DOF short-period maneuvers."""

from __future__ import annotations

import json

import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.jobs import derivatives  # noqa: E402
from analysis.jobs.batch import run_batch  # noqa: E402
from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.models import AnalysisRun  # noqa: E402
from tests import batch_killer  # noqa: E402
from tests import estimation_user_model as user_model  # noqa: E402
from tests.catalog_fill import add_maneuver_record  # noqa: E402
from tests.test_estimation_job import (  # noqa: E402
    UNITS,
    _cli,
    _definition,
    noisy_short_period,
    short_period_fixed,
)

N_GOOD = 4


def fill_batch_catalog(catalog):
    """Four good 10-s short-period maneuvers and, third in id order, one without elevator;
    returns the simulated aircraft's clean aerodynamics (the truth)."""
    catalog.add_aircraft(_definition())
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    for i in range(N_GOOD + 1):
        t, ch = noisy_short_period(ac, tp, t0=1.0, dt=0.4 + 0.05 * i, duration=10.0, seed=i,
                                   noise_seed=20 + i)  # fmt: skip
        if i == 2:
            ch.pop("de")  # the bad maneuver: no elevator channel
        add_maneuver_record(catalog, "ftdb-light", f"B{i}", t, ch, UNITS, "short_period")
    return ac.aero_for("clean")


@pytest.fixture
def batch_catalog(catalog):
    return catalog, fill_batch_catalog(catalog)


def _runs(catalog):
    with catalog.session() as s:
        return {r.id: (r.status, r.error, r.store_path, len(r.estimates), [i.maneuver_id
                for i in r.inputs]) for r in s.query(AnalysisRun).all()}  # fmt: skip


@pytest.mark.parametrize("workers", [1, 2])
def test_batch_records_every_maneuver_and_a_failed_one(batch_catalog, workers):
    catalog, aero = batch_catalog
    seen = []
    res = run_batch(catalog, "type=short_period", model="short_period", method="oe",
                    workers=workers, fixed=short_period_fixed(aero),
                    progress=lambda done, total, item: seen.append((done, total)))  # fmt: skip
    assert [i.maneuver_id for i in res.items] == [1, 2, 3, 4, 5]
    assert (res.n_done, res.n_failed) == (N_GOOD, 1)
    assert seen[-1] == (5, 5) and len(seen) == 5
    bad = res.items[2]
    assert bad.status == "failed" and "de" in bad.error and bad.run_id is not None
    runs = _runs(catalog)
    assert len(runs) == N_GOOD + 1  # one run per maneuver, written by the workers
    status, error, path, n_est, inputs = runs[bad.run_id]
    assert status == "failed" and "lacks channel(s) de" in error and inputs == [3]
    for item in res.items:
        if item.status == "done":
            status, _, path, n_est, inputs = runs[item.run_id]
            assert status == "done" and path and n_est == len(item.estimates)
            assert inputs == [item.maneuver_id]
            assert item.estimates["Cmde"] == pytest.approx(aero.Cmde, rel=0.05)
    if workers == 2:
        assert len({i.worker for i in res.items}) == 2
        # the same numbers as a run in this process (reproducible from the catalog)
        again = run_derivatives(catalog, [4], fixed=short_period_fixed(aero))
        assert again.estimates == res.items[3].estimates
    summary = {r["parameter"]: r for r in res.estimate_summary()}
    assert summary["Cma"]["n"] == N_GOOD


def test_batch_user_model_in_workers_and_cli(batch_catalog, capsys):
    catalog, _ = batch_catalog
    # fresh (spawned) workers import the user's module to find the model
    res = run_batch(catalog, [1, 2], model=user_model.NAME, workers=2,
                    plugins=["tests.estimation_user_model"])  # fmt: skip
    assert res.n_done == 2 and all("Mde" in i.estimates for i in res.items)
    code, out, err = _cli(capsys, "analyze", "batch", "-m", "4,5,3", "--workers", "1",
                          "--method", "ee", "--json")  # fmt: skip
    assert code == 1, err  # a failed maneuver: non-zero exit, the summary still printed
    data = json.loads(out)
    assert (data["done"], data["failed"]) == (2, 1)
    assert [i["maneuver_id"] for i in data["items"]] == [4, 5, 3]
    code, out, err = _cli(capsys, "analyze", "batch", "-m", "3", "--method", "ee")
    assert code == 1, err
    assert "failed maneuvers" in out and "lacks channel(s) de" in out


def test_batch_worker_death_fails_that_maneuver_only(batch_catalog, monkeypatch, capsys):
    """Every worker that runs maneuver 1 dies inside its run (estimate made, run not yet
    written; SIGKILL): Dask runs it once more, then maneuver 1 is failed with the cause, both
    of its runs marked failed (none left 'running'); the other maneuvers run on the workers
    that take the dead one's place. (A worker that exits, ``FTDB_TEST_KILL_HOW=exit``, ends the
    same way for Dask: its nanny sees the process gone.)"""
    how = "signal"
    catalog, aero = batch_catalog
    monkeypatch.setattr(derivatives, "write_series", derivatives.write_series)  # restored after
    batch_killer.install()
    monkeypatch.setenv(batch_killer.KILL_ENV, "1")
    monkeypatch.setenv(batch_killer.HOW_ENV, how)
    res = run_batch(catalog, "type=short_period", workers=2, fixed=short_period_fixed(aero),
                    plugins=["tests.batch_killer"])  # fmt: skip
    assert [i.maneuver_id for i in res.items] == [1, 2, 3, 4, 5]
    assert [i.status for i in res.items] == ["failed", "done", "failed", "done", "done"]
    dead = res.items[0]
    assert "died while running maneuver 1" in dead.error and "KilledWorker" in dead.error
    assert "lacks channel(s) de" in res.items[2].error
    runs = _runs(catalog)
    assert not [r for r in runs.values() if r[0] not in ("done", "failed")]
    first, second = sorted(i for i, r in runs.items() if r[4] == [1])  # the attempt and retry
    assert "died while running maneuver 1 (run again by Dask)" in runs[first][1]
    assert second == dead.run_id
    status, error, path, n_est, inputs = runs[dead.run_id]
    assert (status, inputs, n_est, path) == ("failed", [1], 0, None)
    assert "WorkerDiedError: worker process" in error
    assert len(runs) == N_GOOD + 2  # one run per maneuver, maneuver 1 twice
    for item in res.items:
        if item.status == "done":
            status, _, path, n_est, inputs = runs[item.run_id]
            assert status == "done" and path and n_est == len(item.estimates) > 0
            assert item.estimates["Cmde"] == pytest.approx(aero.Cmde, rel=0.05)
    if how == "signal":  # the CLI's summary names the maneuver and the cause
        code, out, err = _cli(capsys, "analyze", "batch", "-m", "1,2", "--workers", "2",
                              "--plugin", "tests.batch_killer", "--json")  # fmt: skip
        data = json.loads(out)
        assert code == 1 and (data["done"], data["failed"]) == (1, 1), err
        assert "died while running maneuver 1" in data["items"][0]["error"]
