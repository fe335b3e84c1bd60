"""Analysis runs: provenance (inputs with data hashes, code version), done and failed runs."""

from __future__ import annotations

import numpy as np
import pytest

from ftdb.catalog import Catalog, CatalogError
from ftdb.maneuvers import ManeuverSpec, add_maneuvers
from ftdb.models import Maneuver, Record
from ftdb.runs import RunRecorder, code_version, maneuver_data, run_summary
from tests.catalog_fill import AIRCRAFT, add_record_with_data


def _setup(catalog: Catalog) -> int:
    catalog.add_aircraft(AIRCRAFT)
    t = np.arange(0, 60, 0.02)
    rec_id = add_record_with_data(
        catalog, "ac-a", "S1", t, {"alpha": np.sin(t), "q": np.cos(t)}, {"alpha": "rad"}
    )
    with catalog.session() as s:
        rec = s.get(Record, rec_id)
        (m,) = add_maneuvers(s, rec, [ManeuverSpec(10.0, 20.0, "short_period")])
        return m.id


def test_maneuver_data_window_and_hash(catalog: Catalog) -> None:
    mid = _setup(catalog)
    d = maneuver_data(catalog, mid, ["alpha"])
    t, v = d.channel("alpha")
    assert t[0] == pytest.approx(10.0) and t[-1] == pytest.approx(20.0)
    t_all = np.arange(0, 60, 0.02)
    sel = (np.rint(t_all * 1e9) >= 10e9) & (np.rint(t_all * 1e9) <= 20e9)
    np.testing.assert_array_equal(v, np.sin(t_all[sel]))  # exactly the samples written
    assert d.units == {"alpha": "rad"}
    assert maneuver_data(catalog, mid, ["alpha"]).data_hash == d.data_hash
    assert maneuver_data(catalog, mid, ["alpha", "q"]).data_hash != d.data_hash
    with pytest.raises(CatalogError, match="lacks channel.*beta"):
        maneuver_data(catalog, mid, ["alpha", "beta"])


def test_run_done_and_failed(catalog: Catalog) -> None:
    mid = _setup(catalog)
    d = maneuver_data(catalog, mid, ["alpha", "q"])
    with RunRecorder(catalog, kind="derivatives", method="oe", model="sp", inputs=[d]) as run:
        run.add_estimate("Cma", -0.8, 0.01)
        run.result = {"tic": 0.05}
    summary = run_summary(catalog, run.run_id)
    assert summary["status"] == "done" and summary["code_version"] == code_version()
    assert summary["inputs"][0]["data_hash"] == d.data_hash
    assert summary["estimates"][0]["parameter"] == "Cma"
    with pytest.raises(RuntimeError), RunRecorder(catalog, kind="derivatives", inputs=[d]) as bad:
        bad.add_estimate("Cmq", -10.0, 1.0)
        raise RuntimeError("information matrix is singular: Cmq, Cmadot")
    failed = run_summary(catalog, bad.run_id)
    assert failed["status"] == "failed" and "singular" in failed["error"]
    assert failed["estimates"] == []  # nothing half-written


def test_review_is_audited_and_listed(catalog: Catalog, capsys) -> None:
    from ftdb.models import AuditEntry
    from ftdb.permissions import acting_as
    from ftdb.runs import add_review, list_runs
    from tests.test_cli_core import run as cli

    mid = _setup(catalog)
    d = maneuver_data(catalog, mid, ["alpha"])
    with acting_as("ann"), RunRecorder(catalog, kind="derivatives", method="ee", inputs=[d]) as r:
        r.add_estimate("CLa", 5.0, 0.1)  # ann's run: four eyes let the others review it
    with pytest.raises(CatalogError, match="verdict must be one of"):
        add_review(catalog, r.run_id, "maybe")
    add_review(catalog, r.run_id, "rejected", "noisy", user="bob")
    code, out, _ = cli(capsys, "runs", "review", str(r.run_id), "accepted", "-m", "ok")
    assert code == 0
    rows = list_runs(catalog)
    assert rows[0]["review"] == "accepted" and rows[0]["maneuvers"] == 1
    with catalog.session() as s:
        names = [e.user_name for e in s.query(AuditEntry).order_by(AuditEntry.id)]
    assert names == ["ann", "bob", catalog.user]


def _compat(catalog: Catalog, rec_id: int, mid: int | None, verdict: str, params) -> None:
    from ftdb.models import CheckResult

    figures = {"parameters": [
        {"name": n, "value": v, "std_error": se, "free": se is not None, "channel": "alpha",
         "window": None, "reason": why}
        for n, v, se, why in params
    ]}  # fmt: skip
    with catalog.session() as s:
        s.add(CheckResult(record_id=rec_id, maneuver_id=mid, name="compatibility",
                          verdict=verdict, figures=figures))  # fmt: skip


def test_sensor_corrections_are_one_record_level_set(catalog: Catalog) -> None:
    """Per-maneuver checks are pooled (inverse-variance mean of identified estimates, newest
    passed/warned check per maneuver, unidentified ones left out), so every maneuver of the
    record gets the same corrections; a whole-record check takes precedence."""
    from ftdb.runs import sensor_corrections

    mid0 = _setup(catalog)
    with catalog.session() as s:
        rec = s.get(Record, s.get(Maneuver, mid0).record_id)
        specs = [ManeuverSpec(a, a + 10.0, k) for a, k in
                 ((10.0, "dutch_roll"), (25.0, "dutch_roll"), (40.0, "aileron_roll"))]  # fmt: skip
        rec_id, (mid1, mid2, mid3) = rec.id, [m.id for m in add_maneuvers(s, rec, specs)]
    unid = "fixed at 1: not identifiable from this maneuver"
    _compat(catalog, rec_id, mid1, "pass", [("alpha_bias", 0.3, 0.001, None)])  # superseded
    _compat(catalog, rec_id, mid1, "pass",
            [("alpha_bias", 0.010, 0.001, None), ("alpha_scale", 1.0, None, unid)])  # fmt: skip
    _compat(catalog, rec_id, mid2, "warn",
            [("alpha_bias", 0.020, 0.002, None), ("alpha_scale", 1.05, 0.01, None)])  # fmt: skip
    _compat(catalog, rec_id, mid3, "fail", [("alpha_bias", 0.5, 0.0001, None)])
    expected_bias = (0.010 / 0.001**2 + 0.020 / 0.002**2) / (1 / 0.001**2 + 1 / 0.002**2)
    for mid in (mid1, mid2, mid3):
        corr = sensor_corrections(catalog, rec_id, mid)
        assert corr == pytest.approx({"alpha_bias": expected_bias, "alpha_scale": 1.05}, rel=1e-12)
    _compat(catalog, rec_id, None, "pass",
            [("alpha_bias", 0.015, 0.0005, None), ("alpha_scale", 1.06, 0.005, None)])  # fmt: skip
    for mid in (mid1, mid2, mid3):
        corr = sensor_corrections(catalog, rec_id, mid)
        assert corr == pytest.approx({"alpha_bias": 0.015, "alpha_scale": 1.06}, rel=1e-12)
