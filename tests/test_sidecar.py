"""Sidecars carry what the engineers know (mass properties, gravity, calm air, configuration,
maneuvers), validated: a bad value is one line naming the file and the key, and nothing of
the file is written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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
        ({"configuration": {"name": "c", "flap": 10}}, "configuration.flap: unknown key"),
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
    # a maneuver after the record's end (10 s) is refused in the transaction: nothing kept
    late = {**GOOD, "maneuvers": [{"t_start": 12.0, "t_end": 20.0, "type": "short_period"}]}
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(late))
    with pytest.raises(IngestError, match=r"maneuvers\[0\]: t_start 12.0 s is after the record"):
        ingest_path(catalog, csv, profile=prof)
    assert snapshot(catalog) == before


def test_calm_air_turns_ground_velocity_into_air_data(catalog, tmp_path: Path) -> None:
    """GNSS velocity and pressure altitude only: with calm_air the air data are derived and
    say so; without it the file has no qbar (and the hint says how to get it)."""
    from ftdb.derivations import derivation_hint

    t = np.arange(0.0, 5.0, 0.1)
    vn, ve = 60.0 + 0.5 * t, np.full(t.size, -20.0)
    for name, calm in (("calm", True), ("windy", False)):
        rows = ["time,vn,ve,vd,h", "s,m/s,m/s,m/s,m"]
        rows += [f"{a:.1f},{b:.4f},{c:.4f},0,1000" for a, b, c in zip(t, vn, ve, strict=True)]
        csv = tmp_path / f"{name}.csv"
        csv.write_text("\n".join(rows) + "\n", encoding="utf-8")
        (tmp_path / f"{name}.flight.json").write_text(json.dumps({"calm_air": calm}))
        res = ingest_path(catalog, csv, force=True)  # same samples, other sidecar
        chans = {c["name"]: c for c in catalog.record_detail(res.record_id)["channel_list"]}
        if calm:
            assert chans["vtas"]["source_name"] == (
                "vn, ve, vd, h; calm air (sidecar calm_air); ISA temperature at h"
            )
            (df,) = catalog.read_channels(res.record_id, ["vtas", "qbar"]).values()
            v = np.hypot(vn, ve)
            np.testing.assert_allclose(df["vtas"].to_numpy(), v, rtol=1e-6)
            rho = 1.111642  # ICAO standard atmosphere at 1000 m
            np.testing.assert_allclose(df["qbar"].to_numpy(), 0.5 * rho * v**2, rtol=1e-5)
        else:
            assert "vtas" not in chans and "qbar" not in chans
            assert "calm_air in the sidecar" in derivation_hint("qbar")
