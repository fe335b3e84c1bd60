"""Sidecars carry what the engineers know (mass properties, gravity, calm air, configuration,
maneuvers), validated: a bad value is one line naming the file and the key, and nothing of
the file is written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ftdb.models import Configuration, Record
from ingest.pipeline import IngestError, ingest_path
from ingest.sidecar import SidecarError, read_sidecar
from tests.ingest_fixtures import AIRCRAFT, snapshot, write_flight

GOOD = {
    "aircraft": "test-ac",
    "sortie": "S-7",
    "mass": 1085.5,
    "cg_mac": 0.27,
    "ix": 1285.3,
    "iy": 1824.9,
    "iz": 2666.9,
    "ixz": 0.0,
    "gravity": 9.8062,
    "calm_air": True,
    "configuration": {"name": "ferry", "flaps_deg": 0, "gear": True, "mass": 1100.0},
    "maneuvers": [{"t_start": 1.0, "t_end": 9.0, "type": "short_period"}],
}


def _write(folder: Path, data: dict) -> Path:
    path = folder / "x.flight.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_values_are_parsed_in_si(tmp_path: Path) -> None:
    sc = read_sidecar(_write(tmp_path, GOOD))
    keys = ("mass", "cg_mac", "ix", "iy", "iz", "ixz", "gravity", "calm_air")
    assert sc.values == {k: GOOD[k] for k in keys}
    assert sc.calm_air and "mass" not in sc.extra  # not flight metadata
    assert sc.configuration["gear"] == "down"  # stored as the word, like aircraft files


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"mass": "1100 kg"}, "mass: must be a number in kg"),
        ({"mass": -3.0}, "mass: -3 kg is out of range"),
        ({"gravity": 12.0}, "gravity: 12 m/s^2 is out of range"),
        ({"calm_air": "yes"}, "calm_air: must be true or false"),
        ({"iy": True}, "iy: must be a number in kg m^2"),
        ({"configuration": {"name": "c", "flaps_deg": "abc"}}, "configuration.flaps_deg:"),
        ({"configuration": {"name": "c", "gear": "maybe"}}, "configuration.gear:"),
        ({"maneuvers": [{"t_start": 5.0, "t_end": 2.0}]}, "maneuvers[0]: t_start 5.0 s is not"),
        ({"maneuvers": [{"t_start": "a", "t_end": 2.0}]}, "maneuvers[0].t_start: must be a"),
        ({"maneuvers": [{"t_start": 1, "t_end": 2, "type": 3}]}, "maneuvers[0].type: must be"),
    ],
)
def test_bad_values_are_one_line_naming_file_and_key(tmp_path: Path, change, key) -> None:
    with pytest.raises(SidecarError) as exc:
        read_sidecar(_write(tmp_path, {**GOOD, **change}))
    msg = str(exc.value)
    assert msg.startswith(str(tmp_path / "x.flight.json") + ": ")
    assert key in msg and "\n" not in msg


@pytest.fixture
def flight(tmp_path: Path):
    return write_flight(tmp_path / "data", duration=10.0)


def test_values_land_on_the_record(catalog, flight) -> None:
    csv, prof, _ = flight
    catalog.add_aircraft(AIRCRAFT)
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(GOOD))
    res = ingest_path(catalog, csv, profile=prof)
    with catalog.session() as s:
        rec = s.get(Record, res.record_id)
        assert rec.meta["values"]["mass"] == 1085.5 and rec.meta["values"]["calm_air"] is True
        cfg = s.get(Configuration, rec.meta["configuration_id"])
        assert (cfg.name, cfg.gear, cfg.mass) == ("ferry", "down", 1100.0)


def test_bad_sidecar_writes_nothing(catalog, flight) -> None:
    csv, prof, _ = flight
    catalog.add_aircraft(AIRCRAFT)
    before = snapshot(catalog)
    bad = {**GOOD, "maneuvers": [{"t_start": 3.0, "t_end": 3.0}]}
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(bad))
    with pytest.raises(IngestError) as exc:
        ingest_path(catalog, csv, profile=prof)
    assert "flight.flight.json: maneuvers[0]" in str(exc.value)
    assert snapshot(catalog) == before
