"""Correcting the catalog: superseded versions, record and flight deletion, moving a record,
`maneuvers detect --replace` with runs; the audit log says who did what. Runs on SQLite and,
with FTDB_TEST_DB, PostgreSQL."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from sqlalchemy import func, select

from ftdb.catalog import Catalog, PermissionDenied, RequestError
from ftdb.lifecycle import delete_flights, delete_records
from ftdb.maneuvers import ManeuverSpec, add_maneuvers
from ftdb.models import AnalysisRun, AuditEntry, Maneuver, Record, RunInput, User
from ftdb.query import query_maneuvers
from ftdb.testpoints import coverage, import_matrix, match
from tests.catalog_fill import add_record_with_data
from tests.cli_run import run_cli

LIGHT = {
    "name": "light",
    "geometry": {"s": 16.2, "b": 10.9, "cbar": 1.49},
    "configurations": [
        {"name": "clean", "flaps_deg": 0.0, "gear": False, "mass": 1000.0, "cg_mac": 0.25},
        {"name": "landing", "flaps_deg": 30.0, "gear": True, "mass": 1100.0, "cg_mac": 0.27},
    ],
}
HEAVY = {
    "name": "heavy",
    "geometry": {"s": 30.0, "b": 14.0, "cbar": 2.2},
    "configurations": [
        {"name": "cruise", "flaps_deg": 0.0, "gear": "up", "mass": 5000.0, "cg_mac": 0.30},
        {"name": "approach", "flaps_deg": 30.0, "gear": "down", "mass": 5200.0, "cg_mac": 0.32},
    ],
}


_DISTINCT = itertools.count()


def _record(catalog: Catalog, sortie: str, *, flaps_deg: float = 30.0) -> int:
    """A 60 s record at 20 Hz (flaps and gear channels) with two maneuvers at 20 s and 40 s."""
    t = np.arange(0.0, 60.0, 0.05)
    ch = {
        "df": np.full(t.shape, math.radians(flaps_deg)),
        "gear": np.full(t.shape, 1.0 if flaps_deg > 10 else 0.0),
        "de": np.full(t.shape, 1e-3 * next(_DISTINCT)),  # every record its own data hash
    }
    rid = add_record_with_data(catalog, "light", sortie, t, ch, {"df": "rad", "gear": "1"})
    with catalog.session() as s:
        rec = s.get(Record, rid)
        cfg = catalog.find_configuration(s, rec.flight.aircraft_id, "clean")
        specs = [
            ManeuverSpec(t0, t0 + 8.0, "short_period", quality=0.9, configuration_id=cfg.id,
                         condition={"altitude": 3000.0, "mach": 0.3, "mass": 1000.0})
            for t0 in (20.0, 40.0)
        ]  # fmt: skip
        add_maneuvers(s, rec, specs)
    return rid


def _run_on(catalog: Catalog, maneuver_ids: list[int]) -> int:
    """An analysis run (done) whose inputs are the maneuvers."""
    with catalog.session() as s:
        run = AnalysisRun(kind="derivatives", status="done")
        for mid in maneuver_ids:
            m = s.get(Maneuver, mid)
            run.inputs.append(RunInput(maneuver_id=mid, record_id=m.record_id, data_hash="ab" * 32))
        s.add(run)
        s.flush()
        return run.id


def _maneuvers(catalog: Catalog, record_id: int) -> list[Maneuver]:
    with catalog.session() as s:
        q = select(Maneuver).where(Maneuver.record_id == record_id).order_by(Maneuver.id)
        return list(s.scalars(q))


def _audit(catalog: Catalog, action: str) -> list[AuditEntry]:
    with catalog.session() as s:
        return list(s.scalars(select(AuditEntry).where(AuditEntry.action == action)))


def _counts(catalog: Catalog) -> dict[str, int]:
    from ftdb.models import Channel, CheckResult, Flight, RecordFile

    with catalog.session() as s:
        tables = (Record, RecordFile, Channel, CheckResult, Flight, Maneuver, RunInput, AuditEntry)
        return {m.__tablename__: s.scalar(select(func.count()).select_from(m)) for m in tables}


@pytest.fixture
def light(catalog: Catalog) -> Catalog:
    catalog.add_aircraft(LIGHT)
    catalog.add_aircraft(HEAVY)
    return catalog


def test_new_version_supersedes_in_queries_listings_and_coverage(light: Catalog) -> None:
    old = _record(light, "S1")
    new = _record(light, "S1", flaps_deg=29.0)
    with light.session() as s:  # `ingest --force`: the same file (same hash), next version
        rec = s.get(Record, new)
        rec.sha256, rec.version = s.get(Record, old).sha256, 2
    old_ids = [m.id for m in _maneuvers(light, old)]
    new_ids = [m.id for m in _maneuvers(light, new)]
    assert sorted(query_maneuvers(light)["id"]) == new_ids
    assert sorted(query_maneuvers(light, all_versions=True)["id"]) == old_ids + new_ids
    assert sorted(query_maneuvers(light, record=old)["id"]) == old_ids  # named: shown
    assert light.record_detail(old)["superseded"] and not light.record_detail(new)["superseded"]
    assert [r["id"] for r in light.list_records()] == [new]
    assert [r["id"] for r in light.list_records(all_versions=True)] == [old, new]
    (fl,) = light.list_flights()
    assert (fl["records"], fl["maneuvers"]) == (1, 2)
    (fl,) = light.list_flights(all_versions=True)
    assert (fl["records"], fl["maneuvers"]) == (2, 4)
    point = {"name": "P", "maneuver_type": "short_period", "altitude": 3000.0, "mach": 0.3}
    import_matrix(light, "c", [point], aircraft="light")
    assert set(match(light, "c")) == set(new_ids)
    (row,) = coverage(light, "c")
    assert sorted(row["maneuvers"]) == new_ids


def test_delete_record_refuses_runs_then_orphans_them(light: Catalog, capsys) -> None:
    rid = _record(light, "S1")
    other = _record(light, "S2")
    mids = [m.id for m in _maneuvers(light, rid)]
    run_id = _run_on(light, mids[:1])
    before = _counts(light)
    code, out, err = run_cli(capsys, "records", "delete", str(rid), "--yes")
    assert code == 2 and err.count("\n") == 1 and f"runs {run_id}" in err, err
    assert "--orphan-runs" in err and _counts(light) == before
    code, out, err = run_cli(capsys, "records", "delete", str(rid), "--orphan-runs")  # no tty
    assert code == 2 and "--yes" in err and _counts(light) == before
    code, out, err = run_cli(capsys, "records", "delete", str(rid), "--orphan-runs", "--yes")
    assert code == 0 and "deleted" in out, err
    after = _counts(light)
    assert after["records"] == before["records"] - 1
    assert after["maneuvers"] == before["maneuvers"] - 2
    assert after["run_inputs"] == before["run_inputs"]
    with light.session() as s:
        run = s.get(AnalysisRun, run_id)
        (ri,) = run.inputs
        assert ri.maneuver_id is None and ri.record_id is None and ri.data_hash == "ab" * 32
        assert f"maneuver {mids[0]}" in ri.removed and f"record {rid}" in ri.removed
        assert f"by {light.user}" in ri.removed
    code, out, _ = run_cli(capsys, "runs", "show", str(run_id), "--json")
    assert code == 0 and f"maneuver {mids[0]}" in json.loads(out)["inputs"][0]["removed"]
    (entry,) = _audit(light, "delete")
    assert (entry.entity, entry.entity_id, entry.user_name) == ("record", rid, light.user)
    assert entry.changes["maneuvers"] == 2 and entry.changes["runs_marked"] == [run_id]
    assert [m.id for m in _maneuvers(light, other)]  # the other record untouched


def test_delete_flight_and_permissions(light: Catalog, capsys) -> None:
    rid = _record(light, "S1")
    _record(light, "S2")
    with light.session() as s:
        fid = s.get(Record, rid).flight_id
    plan = delete_flights(light, [fid], dry_run=True)
    assert plan.records == (rid,) and plan.maneuvers == 2 and not plan.done
    with light.session() as s:  # a viewer may not delete
        s.add(User(name="vera", role="viewer"))
    with pytest.raises(PermissionDenied, match="vera"):
        delete_records(light, [rid], user="vera")
    with pytest.raises(RequestError, match="no record 999"):
        delete_records(light, [rid, 999])
    code, out, err = run_cli(capsys, "flights", "delete", str(fid), "--yes")
    assert code == 0 and "1 flight(s)" in out, err
    assert [f["sortie"] for f in light.list_flights()] == ["S2"]
    entries = {(e.entity, e.entity_id) for e in _audit(light, "delete")}
    assert entries == {("record", rid), ("flight", fid)}
    code, out, _ = run_cli(capsys, "records", "audit", "--json")
    shown = [(e["entity"], e["entity_id"], e["action"], e["user"]) for e in json.loads(out)]
    assert shown[:2] == [
        ("flight", fid, "delete", light.user),
        ("record", rid, "delete", light.user),
    ]


def test_set_record_moves_and_rederives(light: Catalog, capsys) -> None:
    rid = _record(light, "S1", flaps_deg=30.0)  # flaps 30, gear down: 'landing' / 'approach'
    run_id = _run_on(light, [_maneuvers(light, rid)[0].id])
    code, out, err = run_cli(capsys, "records", "set", str(rid), "--aircraft", "heavy", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["runs"] == [run_id] and res["notes"] == [
        f"flight {res['record']['flight_id'][0]} has no record now (`ftdb flights delete`)"
    ]
    with light.session() as s:
        heavy = light.aircraft(s, "heavy")
        approach = light.find_configuration(s, heavy.id, "approach")
        rec = s.get(Record, rid)
        assert rec.flight.aircraft_id == heavy.id and rec.flight.sortie == "S1"
    for m in _maneuvers(light, rid):
        assert (m.aircraft_id, m.configuration_id) == (heavy.id, approach.id)
        assert (m.mass, m.cg_mac) == (5200.0, 0.32)
        assert (m.altitude, m.mach) == (3000.0, 0.3)  # measured condition kept
    (entry,) = _audit(light, "set")
    assert entry.user_name == light.user and entry.changes["runs_using_maneuvers"] == [run_id]
    assert entry.changes["flight_id"][0] != entry.changes["flight_id"][1]
    # the record's configuration is preferred among the matching ones; a bad name is refused
    before = _counts(light)
    code, _, err = run_cli(capsys, "records", "set", str(rid), "--configuration", "aproach")
    assert code == 2 and "did you mean 'approach'" in err and _counts(light) == before
    code, _, err = run_cli(capsys, "records", "set", str(rid), "--aircraft", "nosuch")
    assert code == 2 and "unknown aircraft 'nosuch'" in err and _counts(light) == before


def test_replace_keeps_auto_maneuvers_runs_used(light: Catalog) -> None:
    rid = _record(light, "S1")
    used, free = _maneuvers(light, rid)
    run_id = _run_on(light, [used.id])
    with light.session() as s:
        rec = s.get(Record, rid)
        specs = [ManeuverSpec(21.0, 27.0, "short_period"), ManeuverSpec(41.0, 47.0, "phugoid")]
        rows = add_maneuvers(s, rec, specs, replace_auto=True)
        assert [(r.t_start, r.type) for r in rows] == [(41.0, "phugoid")]
    kept = [(m.t_start, m.type) for m in _maneuvers(light, rid)]
    assert sorted(kept) == [(used.t_start, "short_period"), (41.0, "phugoid")]
    assert free.t_start == 40.0
    with light.session() as s:
        assert [i.maneuver_id for i in s.get(AnalysisRun, run_id).inputs] == [used.id]


def test_one_configuration_is_the_default() -> None:
    from ingest.segmentation.configuration import ConfigurationInfo, match_configuration

    only = ConfigurationInfo(1, "clean")
    assert match_configuration([only], {}) == (only, "")
    two = [only, ConfigurationInfo(2, "landing", 30.0, "down")]
    assert match_configuration(two, {})[0] is None
    assert match_configuration([only], {"flaps_deg": 30.0})[0] is None  # measured: no match
