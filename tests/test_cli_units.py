"""Display units at the edge: factors against pint, unit labels in table and CSV headers,
rounding in tables, exact numbers in CSV/JSON, readable configurations, the --units option
and the `units` setting."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import pytest

from app.display.units import (
    CONVERSIONS,
    FIELDS,
    Display,
    configuration_label,
    exact,
    exact_data,
    significant,
)
from ftdb.settings import UNIT_SYSTEMS, SettingsError, load_settings
from tests.cli_run import run_cli


def test_every_conversion_agrees_with_pint() -> None:
    pint = pytest.importorskip("pint")
    ureg = pint.UnitRegistry()
    si_names = {"m": "m", "m/s": "m/s", "rad": "rad", "rad/s": "rad/s", "K": "K", "Pa": "Pa",
                "kg": "kg", "N": "N", "kg m^2": "kg*m**2", "m^2": "m**2",
                "m/s^2": "m/s**2"}  # fmt: skip
    assert set(CONVERSIONS) == set(si_names)
    for si, systems in CONVERSIONS.items():
        assert set(systems) <= set(UNIT_SYSTEMS) - {"si"}
        for system, (_, factor, offset, pint_name) in systems.items():
            for x in (0.0, 1.0, 300.0):
                want = ureg.Quantity(x, si_names[si]).to(pint_name).magnitude
                got = x * factor + offset
                assert math.isclose(got, want, rel_tol=1e-12, abs_tol=1e-9), (si, system, x)
    for f in FIELDS.values():  # every field's SI unit is one the table knows (or a fixed one)
        assert f.si in CONVERSIONS or f.si in ("", "s", "deg"), f


def test_headers_cells_and_exact_values() -> None:
    si, ftd, us = Display("si"), Display("ft-kt-deg"), Display("us")
    assert [si.header(c) for c in ("altitude", "vcas", "mach", "s_ref_m2", "id")] == [
        "altitude [m]", "vcas [m/s]", "mach", "s_ref [m^2]", "id"]  # fmt: skip
    assert [ftd.header(c) for c in ("altitude", "vcas", "alpha_trim", "qbar")] == [
        "altitude [ft]", "vcas [kt]", "alpha_trim [deg]", "qbar [Pa]"]  # fmt: skip
    assert us.header("qbar") == "qbar [psf]" and us.header("ix") == "ix [slug ft^2]"
    # tables: the field's SI resolution carried over (1 m -> 1 ft, 1e-4 rad -> 0.01 deg)
    assert si.cell("altitude", 6006.041192533335) == "6006"
    assert ftd.cell("altitude", 6006.041192533335) == "19705"
    assert ftd.cell("vcas", 142.94220263703704) == "277.9"
    assert ftd.cell("alpha_trim", 0.02354578104715868) == "1.35"
    assert si.cell("mach", 0.6004414666666668) == "0.600"
    assert us.cell("ix", 1285.32) == "948"
    assert si.cell("k", 0.0509243) == "0.05092"  # no known field: 4 significant digits
    assert si.cell("x", 0.05) == "0.05" and si.cell("x", -1.23e-5) == "-1.230e-05"
    assert si.cell("runs", [2, 21]) == "2, 21" and si.cell("x", None) == ""
    assert significant(12345.678) == "12346" and significant(-0.0) == "0"
    assert si.cell("t_start", 0.0) == "0.00" and si.cell("t_start", -0.001) == "0.00"
    # CSV/JSON: full precision without float noise; JSON converted keys carry the unit
    assert exact(13.920000000000002) == 13.92 and exact(0.1 + 0.2) == 0.3
    assert exact(math.inf) == math.inf and exact(3) == 3 and exact("a") == "a"
    assert exact_data({"a": [0.1 + 0.2, {"b": 1 / 3}]}) == {"a": [0.3, {"b": 0.333333333333}]}
    rec = ftd.record({"altitude": 1000.0, "vcas": 13.920000000000002, "mach": 0.5, "name": "x"})
    assert rec == {"altitude_ft": 3280.83989501, "vcas_kt": 27.0583153348, "mach": 0.5,
                   "name": "x"}  # fmt: skip
    with pytest.raises(ValueError, match="use one of si, us, ft-kt-deg"):
        Display("imperial")


def test_configurations_read_as_people_say_them() -> None:
    assert configuration_label({"name": "landing"}) == "landing"
    assert configuration_label({"name": "landing", "flaps_deg": 30, "gear": "down"}) == (
        "landing (flaps 30°, gear down)"
    )
    row = {"flaps_deg": 30.0, "gear": "down", "speed_brake": "retracted", "stores": "none"}
    assert configuration_label("landing", row) == "landing (flaps 30°, gear down)"
    assert configuration_label({"flaps": 10, "speed_brake": "extended"}) == (
        "flaps 10°, speed brake extended"
    )
    assert Display().cell("configuration", {"name": "landing"}) == "landing"


def test_units_setting_from_file_and_environment(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("FTDB_UNITS", raising=False)
    cfg = tmp_path / "ftdb.toml"
    cfg.write_text('units = "ft-kt-deg"\n')
    assert load_settings(config_file=cfg).units == "ft-kt-deg"
    monkeypatch.setenv("FTDB_UNITS", "us")
    s = load_settings(config_file=cfg)
    assert s.units == "us" and s.sources["units"] == "env FTDB_UNITS"
    cfg.write_text('units = "imperial"\n')
    monkeypatch.delenv("FTDB_UNITS")
    with pytest.raises(SettingsError, match=r"units = 'imperial' \(file .*ftdb.toml\): use one"):
        load_settings(config_file=cfg)


@pytest.fixture(scope="module")
def units_catalog(tmp_path_factory):
    """A catalog with one maneuver of known flight condition (altitude 1000 m, vcas 13.92 m/s,
    landing configuration with flaps 30 and gear down)."""
    import numpy as np

    from analysis.estimation.synthetic import AIRCRAFT
    from benchmarks._common import sqlite_catalog, store_record
    from ftdb.maneuvers import ManeuverSpec, add_maneuvers
    from ftdb.models import Configuration, Maneuver

    root = tmp_path_factory.mktemp("units")
    cat = sqlite_catalog(root, "u-ac", AIRCRAFT)
    t = np.arange(0.0, 5.0, 0.1)
    with cat.session() as s:
        rec = store_record(cat, s, "u-ac", "U1", t, {"q": np.zeros_like(t)}, {"q": "rad/s"})
        ac = cat.aircraft(s, "u-ac")
        cfg = s.get(Configuration, ac.configurations[0].id)
        cfg.name, cfg.flaps_deg, cfg.gear = "landing", 30.0, "down"
        (m,) = add_maneuvers(s, rec, [ManeuverSpec(t_start=0.5, t_end=4.5, type="short_period",
                                                   configuration_id=cfg.id)])  # fmt: skip
        s.flush()
        man = s.get(Maneuver, m.id)
        man.altitude, man.vcas, man.mach = 1000.0, 13.920000000000002, 0.0409243
    return cat


def _env(monkeypatch, cat, units=None):
    monkeypatch.setenv("FTDB_URL", cat.settings.url)
    monkeypatch.setenv("FTDB_DATA", cat.settings.data)
    monkeypatch.delenv("FTDB_CONFIG", raising=False)
    if units is None:
        monkeypatch.delenv("FTDB_UNITS", raising=False)
    else:
        monkeypatch.setenv("FTDB_UNITS", units)


def test_query_table_csv_and_json_in_the_chosen_units(units_catalog, monkeypatch, capsys):
    _env(monkeypatch, units_catalog)
    code, out, err = run_cli(capsys, "maneuvers", "query")
    assert code == 0, err
    assert "altitude [m]" in out and "vcas [m/s]" in out and "landing (flaps 30°, gear down)" in out
    assert " 1000 " in out and " 13.9 " in out and "0.041" in out  # rounded cells
    code, out, err = run_cli(capsys, "--units", "ft-kt-deg", "maneuvers", "query", "--csv")
    assert code == 0, err
    (row,) = list(csv.DictReader(io.StringIO(out)))
    assert row["altitude [ft]"] == "3280.83989501" and row["vcas [kt]"] == "27.0583153348"
    assert row["mach"] == "0.0409243"
    code, out, _ = run_cli(capsys, "maneuvers", "query", "--csv")  # SI, labelled, no noise
    (row,) = list(csv.DictReader(io.StringIO(out)))
    assert row["vcas [m/s]"] == "13.92" and row["altitude [m]"] == "1000.0"
    # JSON: SI with the API's keys, whatever the setting; converted only on --units
    _env(monkeypatch, units_catalog, units="us")
    code, out, _ = run_cli(capsys, "maneuvers", "query", "--json")
    (rec,) = json.loads(out)
    assert rec["vcas"] == 13.92 and rec["altitude"] == 1000.0 and "vcas_kt" not in rec
    code, out, _ = run_cli(capsys, "maneuvers", "query")  # the setting: tables in us
    assert "altitude [ft]" in out and "3281" in out
    code, out, _ = run_cli(capsys, "--units", "us", "maneuvers", "query", "--json")
    (rec,) = json.loads(out)
    assert rec["vcas_kt"] == 27.0583153348 and "vcas" not in rec
    code, _, err = run_cli(capsys, "--units", "imperial", "flights", "list")
    assert code == 2 and "--units 'imperial': use one of si, us, ft-kt-deg" in err
