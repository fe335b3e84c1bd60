"""ftdb.sim.demo.generate writes what docs/architecture.md promises, deterministically."""

from __future__ import annotations

import csv
import json
import math
import tomllib

import numpy as np
import pytest

from ftdb import atmosphere as isa
from ftdb.sim import get_aircraft
from ftdb.sim.demo import COLUMNS, TIME_COLUMN, generate, sensor_positions
from ftdb.vocab import CHANNELS_BY_NAME, INPUT_TYPES, MANEUVER_TYPES


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return generate(out, quick=True, seed=11)


def test_layout_and_manifest(demo):
    out = demo.out_dir
    assert sorted(p.name for p in (out / "aircraft").iterdir()) == ["ftdb-jet.toml",
                                                                    "ftdb-light.toml"]  # fmt: skip
    assert len(demo.flights) == 2 and any(f.turbulence for f in demo.flights)
    for f in demo.flights:
        for rel in (f.csv, f.sidecar, f.truth):
            assert (out / rel).is_file(), rel
    assert {f.aircraft for f in demo.flights} == {"ftdb-light", "ftdb-jet"}


def test_csv_header_units_rates_and_blanks(demo):
    out = demo.out_dir
    f = demo.flights[0]
    with open(out / f.csv, newline="") as fh:
        rows = list(csv.reader(fh))
    names, units, data = rows[0], rows[1], rows[2:]
    assert names == [TIME_COLUMN.source] + [c.source for c in COLUMNS]
    assert units == [TIME_COLUMN.unit] + [c.unit for c in COLUMNS]
    assert all(c.canonical in CHANNELS_BY_NAME for c in COLUMNS)
    assert len(data) == round(f.duration * 50) + 1
    t = np.array([float(r[0]) for r in data])
    assert np.allclose(np.diff(t), 0.02)
    col = {n: i for i, n in enumerate(names)}
    every = {"fast": 1, "gps": 5, "temperature": 10, "fuel": 50}
    for c in COLUMNS:
        filled = np.array([r[col[c.source]] != "" for r in data])
        expected = np.zeros(len(data), bool)
        expected[:: every[c.group]] = True
        np.testing.assert_array_equal(filled, expected, err_msg=c.source)


def test_csv_values_are_the_measured_record_in_source_units(demo):
    out = demo.out_dir
    for f in demo.flights:
        truth = json.loads((out / f.truth).read_text())
        with open(out / f.csv, newline="") as fh:
            rows = list(csv.reader(fh))
        col = {n: i for i, n in enumerate(rows[0])}
        first = rows[2]
        trim = truth["maneuvers"][0]["trim"]
        ac = get_aircraft(f.aircraft)
        sign = -1.0 if ac.sign_convention["elevator"] == "te_up_positive" else 1.0
        # elevator in the aircraft's own convention, degrees (sensor bias 0.1 deg, noise small)
        assert float(first[col["ELEV_POS"]]) == pytest.approx(
            sign * (math.degrees(trim["de"]) + 0.1), abs=0.15)  # fmt: skip
        assert float(first[col["TAS"]]) * 1852 / 3600 == pytest.approx(
            1.01 * trim["vtas"] + 0.4, abs=1.5)  # fmt: skip
        assert float(first[col["ALT_PRESS"]]) * 0.3048 == pytest.approx(trim["altitude"], abs=15)
        assert float(first[col["ACC_Z"]]) == pytest.approx(-1.0, abs=0.15)
        tt = isa.total_temperature(isa.temperature(trim["altitude"]), trim["mach"])
        assert float(first[col["TOTAL_TEMP"]]) == pytest.approx(float(tt) - 273.15 + 0.4, abs=0.5)


def test_aircraft_toml_matches_definition(demo):
    for name in ("ftdb-light", "ftdb-jet"):
        data = tomllib.loads((demo.out_dir / "aircraft" / f"{name}.toml").read_text())
        ac = get_aircraft(name)
        assert data["name"] == name and data["hq_class"] in ("I", "II", "III", "IV")
        assert set(data["geometry"]) == {"s", "b", "cbar"}
        assert set(data["sign_convention"]) == {"elevator", "aileron", "rudder"}
        th = data["thrust"]
        shape = np.asarray(th["thrust"]).shape
        assert shape == (len(th["mach"]), len(th["altitude"]), len(th["throttle"]))
        np.testing.assert_array_equal(th["thrust"], ac.thrust.table())  # exact deck
        keys = {"name", "flaps_deg", "gear", "speed_brake", "stores", "control_law", "mass",
                "cg_mac", "ix", "iy", "iz", "ixz"}  # fmt: skip
        assert all(set(c) == keys for c in data["configurations"])
        assert [c["name"] for c in data["configurations"]] == list(ac.config_names)
        pred, true = data["predicted"], ac.aero_for("clean")
        for k, err in ac.predicted_errors.items():
            if k in ("CD0", "k"):
                continue
            assert pred[k] == pytest.approx(getattr(true, k) * (1 + err), abs=2e-6), k
        assert pred["polar"]["cd0"] == pytest.approx(true.CD0 * (1 + ac.predicted_errors["CD0"]))
        positions = data.pop("sensor_positions")  # the demo instrumentation, job-readable
        assert positions == {k: list(v) for k, v in sensor_positions(name).items()}
        assert data == json.loads(json.dumps(ac.to_definition()))


def test_sidecar_and_truth_content(demo):
    out = demo.out_dir
    for f in demo.flights:
        side = json.loads((out / f.sidecar).read_text())
        assert {"aircraft", "sortie", "date", "crew", "notes", "configuration"} <= set(side)
        assert side["aircraft"] == f.aircraft and side["file"] == f"{f.name}.csv"
        truth = json.loads((out / f.truth).read_text())
        ac = get_aircraft(f.aircraft)
        for cfg, aero in truth["aero"].items():
            assert aero == ac.aero_for(cfg).as_dict()
        assert truth["sensors"]["errors"]["alpha_vane"]["scale"] == 1.06
        assert len(truth["maneuvers"]) == f.n_maneuvers
        for m in truth["maneuvers"]:
            assert m["maneuver_type"] in MANEUVER_TYPES and m["input_type"] in INPUT_TYPES
        assert {c["source"] for c in truth["columns"]} == {c.source for c in COLUMNS} | {"TIME"}


def test_generation_is_deterministic(demo, tmp_path):
    again = generate(tmp_path, quick=True, seed=11)
    assert [f.name for f in again.flights] == [f.name for f in demo.flights]
    for f in demo.flights:
        for rel in (f.csv, f.sidecar, f.truth):
            assert (demo.out_dir / rel).read_bytes() == (tmp_path / rel).read_bytes(), rel
    for rel in demo.aircraft:
        assert (demo.out_dir / rel).read_bytes() == (tmp_path / rel).read_bytes()
