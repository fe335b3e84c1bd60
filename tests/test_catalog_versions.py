"""End to end on a simulated sortie through the real ingest: `maneuvers detect --replace` once
a run used a maneuver, `ingest --force` superseding, deleting the newest version, and moving
the record to an aircraft with one configuration."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from sqlalchemy import select

from ftdb.catalog import Catalog
from ftdb.models import AnalysisRun, Maneuver, RunInput
from ftdb.query import query_maneuvers
from ftdb.sim import Leg, SortiePlan, demo_sensors, fly_sortie
from ftdb.sim.definition import aircraft_toml
from ftdb.sim.demo import write_csv
from ftdb.sim.fleet import get_aircraft
from tests.cli_run import run_cli

ONE_CONFIG = {
    "name": "jet-one",
    "geometry": {"s": 30.0, "b": 14.0, "cbar": 2.2},
    "configurations": [{"name": "only", "flaps_deg": 0.0, "mass": 7000.0, "cg_mac": 0.3}],
}


@pytest.fixture(scope="module")
def sortie():
    plan = SortiePlan("VER-1", (Leg(6000.0, 190.0, "clean", ("short_period_3211",
                                                            "aileron_doublet")),))  # fmt: skip
    return fly_sortie("ftdb-jet", plan, seed=5, sensors=demo_sensors("ftdb-jet"))


def _auto(catalog: Catalog, record_id: int) -> list[Maneuver]:
    with catalog.session() as s:
        q = select(Maneuver).where(Maneuver.record_id == record_id, Maneuver.source == "auto")
        return list(s.scalars(q.order_by(Maneuver.t_start)))


def test_replace_force_delete_and_move(catalog: Catalog, sortie, tmp_path: Path, capsys) -> None:
    (tmp_path / "ftdb-jet.toml").write_text(aircraft_toml(get_aircraft("ftdb-jet")))
    csv = tmp_path / "VER-1.csv"
    write_csv(csv, sortie, "ftdb-jet")
    catalog.add_aircraft_file(tmp_path / "ftdb-jet.toml")
    catalog.add_aircraft(ONE_CONFIG)
    code, out, err = run_cli(capsys, "ingest", str(csv), "-a", "ftdb-jet", "--json")
    assert code == 0, err
    rid = json.loads(out)["results"][0]["record_id"]
    auto = _auto(catalog, rid)
    assert len(auto) == 2, [(m.type, m.t_start) for m in auto]
    with catalog.session() as s:  # a run used the first maneuver
        run = AnalysisRun(kind="derivatives", status="done")
        run.inputs.append(RunInput(maneuver_id=auto[0].id, record_id=rid, data_hash="0" * 64))
        s.add(run)
        s.flush()
        run_id = run.id
    code, out, err = run_cli(capsys, "maneuvers", "detect", str(rid), "--replace", "--json")
    assert code == 0, err
    data = json.loads(out)
    kept = f"maneuver(s) {auto[0].id} kept"
    assert data["replaced"] == 1 and any(kept in n for n in data["notes"])
    after = _auto(catalog, rid)
    assert len(after) == 2 and after[0].id == auto[0].id
    assert abs(after[1].t_start - auto[1].t_start) < 1e-6  # the other one detected again
    with catalog.session() as s:
        assert [i.maneuver_id for i in s.get(AnalysisRun, run_id).inputs] == [auto[0].id]

    # ingest --force: version 2 supersedes version 1 everywhere unless asked
    code, out, err = run_cli(capsys, "ingest", str(csv), "-a", "ftdb-jet", "--force", "--json")
    assert code == 0, err
    rid2 = json.loads(out)["results"][0]["record_id"]
    current = query_maneuvers(catalog)
    assert set(current["record_id"]) == {rid2}
    both = query_maneuvers(catalog, all_versions=True)
    assert set(both["record_id"]) == {rid, rid2}
    code, out, _ = run_cli(capsys, "maneuvers", "query", "--json")
    assert {r["record_id"] for r in json.loads(out)} == {rid2}
    code, out, _ = run_cli(capsys, "maneuvers", "query", "--all-versions", "--json")
    assert len(json.loads(out)) == len(both)
    code, out, _ = run_cli(capsys, "flights", "list", "--json")
    assert json.loads(out)[0]["records"] == 1

    # deleting version 2 makes version 1 current again
    code, out, err = run_cli(capsys, "records", "delete", str(rid2), "--yes")
    assert code == 0 and "deleted" in out, err
    assert set(query_maneuvers(catalog)["record_id"]) == {rid}

    # moved to an aircraft with one configuration: every maneuver gets it, mass from it
    code, out, err = run_cli(capsys, "records", "set", str(rid), "-a", "jet-one", "--json")
    assert code == 0, err
    assert json.loads(out)["runs"] == [run_id]
    with catalog.session() as s:
        only = catalog.find_configuration(s, catalog.aircraft(s, "jet-one").id, "only")
        rows = s.scalars(select(Maneuver).where(Maneuver.record_id == rid)).all()
        assert rows and all(m.configuration_id == only.id for m in rows)
        assert all(m.mass is not None and abs(m.mass - 7000.0) < 700.0 for m in rows)


def test_one_configuration_aircraft_gives_it_at_ingest(catalog: Catalog, tmp_path: Path) -> None:
    from ingest.pipeline import ingest_path
    from tests.ingest_fixtures import AIRCRAFT, write_flight

    catalog.add_aircraft(AIRCRAFT)  # one configuration, 'clean'
    csv, prof, _ = write_flight(tmp_path, duration=20.0)
    side = {"aircraft": "test-ac", "sortie": "ONE", "maneuvers": [
        {"t_start": 2.0, "t_end": 8.0, "type": "short_period", "name": "SP-1"}]}  # fmt: skip
    csv.with_suffix(".flight.json").write_text(json.dumps(side), encoding="utf-8")
    res = ingest_path(catalog, csv, profile=str(prof))
    assert res.status == "ingested", res
    with catalog.session() as s:
        clean = catalog.find_configuration(s, catalog.aircraft(s, "test-ac").id, "clean")
        rows = s.scalars(select(Maneuver).where(Maneuver.record_id == res.record_id)).all()
        assert rows and all(m.configuration_id == clean.id for m in rows)
        assert any(m.source == "sidecar" for m in rows)
