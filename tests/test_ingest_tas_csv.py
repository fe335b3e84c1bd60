"""The most common flight-test CSV end to end through the CLI: TAS and pressure altitude (no
static or impact pressure, no qbar, no Mach), attitudes, rates, accelerations and controls,
exported with a header of names and a units row, ingested with a profile and a sidecar, then
analysed by `ftdb analyze derivatives` and `ftdb analyze polar` with no extra columns.

Truth: the ftdb.sim 6-DOF model (ISA day, no wind). Short period: ftdb-light clean, 1500 m,
60 m/s, elevator 3211 recorded trailing edge up positive (the aircraft file says so), seeded
white noise as in tests/test_estimation_sim6dof.py; the primary derivatives within 10 %.
Polar: ftdb-jet roller coaster (analysis.polar.simulate), CD0 within 3 % and k within 5 %, as
in tests/test_polar_job.py. qbar derived from TAS, h and the ISA temperature: within 0.1 %.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import select

from ftdb.models import CheckResult
from ftdb.sim.definition import dumps_toml
from tests.catalog_fill import sim_aircraft_definition
from tests.cli_run import run_cli

sim = pytest.importorskip("ftdb.sim")

KT, FT, G0 = 0.514444, 0.3048, 9.80665
DEG = np.pi / 180.0
# source column, canonical, unit in the file, factor from SI to that unit, decimals
COLUMNS = [
    ("TAS", "vtas", "kt", 1 / KT, 3),
    ("ALT", "h", "ft", 1 / FT, 2),
    ("AOA", "alpha", "deg", 1 / DEG, 4),
    ("AOS", "beta", "deg", 1 / DEG, 4),
    ("PITCH", "theta", "deg", 1 / DEG, 4),
    ("ROLL", "phi", "deg", 1 / DEG, 4),
    ("P", "p", "deg/s", 1 / DEG, 4),
    ("Q", "q", "deg/s", 1 / DEG, 4),
    ("R", "r", "deg/s", 1 / DEG, 4),
    ("NX", "ax", "g", 1 / G0, 5),
    ("NY", "ay", "g", 1 / G0, 5),
    ("NZ", "az", "g", 1 / G0, 5),
    ("ELEV", "de", "deg", 1 / DEG, 4),
    ("AIL", "da", "deg", 1 / DEG, 4),
    ("RUD", "dr", "deg", 1 / DEG, 4),
    ("THR", "throttle", "%", 100.0, 3),
]
PROFILE = "\n".join(
    ['name = "export"', 'version = "1"', "[time]", 'channel = "TIME"', 'format = "s"', "[channels]"]
    + [f'{src} = {{ to = "{canon}", unit = "{unit}" }}' for src, canon, unit, *_ in COLUMNS]
)


def _export(folder: Path, name: str, t: np.ndarray, si: dict[str, np.ndarray], side: dict):
    """Write NAME.csv as an engineer exports it, and its sidecar."""
    head = ["TIME"] + [c[0] for c in COLUMNS]
    units = ["s"] + [c[2] for c in COLUMNS]
    cols = [np.round(t, 4)] + [np.round(si[c] * f, d) for _s, c, _u, f, d in COLUMNS]
    lines = [",".join(head), ",".join(units)]
    lines += [",".join(f"{v:g}" for v in row) for row in zip(*cols, strict=True)]
    csv = folder / f"{name}.csv"
    csv.write_text("\n".join(lines) + "\n", encoding="utf-8")
    (folder / f"{name}.flight.json").write_text(json.dumps(side), encoding="utf-8")
    return csv


def _sidecar(aircraft: str, sortie: str, t_end: float, mtype: str) -> dict:
    man = {"t_start": 0.0, "t_end": t_end, "type": mtype}
    return {"aircraft": aircraft, "configuration": "clean", "sortie": sortie, "maneuvers": [man]}


def _short_period(folder: Path):
    """ftdb-light 3211 with noise; the file records the elevator trailing edge up positive."""
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    de = {"de": lambda t: sim.inputs.multistep(t, t0=2.0, dt=0.45, amplitude=0.03)}
    res = sim.simulate(ac, tp, duration=15.0, inputs=de, dt=0.005, rate=50.0, seed=1)
    rng = np.random.default_rng(1)
    si = {c: np.asarray(res.true[c], float) for _s, c, *_ in COLUMNS}
    for k, s in {"alpha": 0.1 * DEG, "q": 0.1 * DEG, "az": 0.03}.items():
        si[k] = si[k] + s * rng.standard_normal(si[k].size)
    si["de"] = -si["de"]  # as recorded
    side = _sidecar("ftdb-light", "SP-1", float(res.t[-1]), "short_period")
    return _export(folder, "sp", res.t, si, side), res, ac.aero_for("clean")


def _roller_coaster(folder: Path):
    from analysis.polar.simulate import simulate_6dof_maneuver, thrust_table_of

    sm = simulate_6dof_maneuver("roller_coaster", rng=np.random.default_rng(40))
    d = sm.data
    si = {c: np.asarray(getattr(d, c), float) for _s, c, *_ in COLUMNS if hasattr(d, c)}
    table = thrust_table_of(sim.get_aircraft("ftdb-jet"))
    grid = np.linspace(0, 1, 401)
    flown = zip(sm.clean.thrust, sm.clean.mach, sm.clean.h, strict=True)
    si["throttle"] = np.array([np.interp(f, table(m, h, grid), grid) for f, m, h in flown])
    for c in ("de", "da", "dr"):
        si.setdefault(c, np.zeros(d.n))
    side = _sidecar("ftdb-jet", "RC-1", float(d.time[-1]), "roller_coaster")
    return _export(folder, "rc", d.time, si, side), sm


def _jet_definition() -> dict:
    ac = sim.get_aircraft("ftdb-jet")
    deck = ac.thrust
    d = sim_aircraft_definition("ftdb-jet", "IV")
    d["thrust"] = {"mach": list(deck.mach), "altitude": list(deck.altitude),
                   "throttle": list(deck.throttle), "thrust": deck.table().tolist(),
                   "uncertainty": deck.uncertainty, "tilt": deck.tilt}  # fmt: skip
    d["sign_convention"] = dict(ac.sign_convention)
    return d


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("export")
    (folder / "export.toml").write_text(PROFILE + "\n", encoding="utf-8")
    sp_csv, sp_res, aero = _short_period(folder)
    rc_csv, rc = _roller_coaster(folder)
    return folder, sp_csv, sp_res, aero, rc_csv, rc


def test_tas_altitude_csv_through_ingest_and_both_analyses(catalog, files, capsys, tmp_path):
    folder, sp_csv, sp_res, aero, rc_csv, rc = files
    light = sim_aircraft_definition("ftdb-light", "I")
    light["sign_convention"] = {"elevator": "trailing_edge_up_positive"}
    for d in (light, _jet_definition()):
        path = tmp_path / f"{d['name']}.toml"
        path.write_text(dumps_toml(d), encoding="utf-8")
        code, _, err = run_cli(capsys, "aircraft", "add", str(path))
        assert code == 0, err
    prof = str(folder / "export.toml")
    code, out, err = run_cli(capsys, "ingest", str(sp_csv), str(rc_csv), "--profile", prof,
                             "--config", "segment=off", "--json")  # fmt: skip
    assert code == 0, err
    results = json.loads(out)["results"]
    assert [r["status"] for r in results] == ["ingested", "ingested"]

    # derived, marked, with the inputs and the ISA temperature said
    rec = results[0]["record_id"]
    detail = catalog.record_detail(rec)
    chans = {c["name"]: c for c in detail["channel_list"]}
    for name in ("qbar", "mach", "rho", "vcas", "veas", "ps", "qc"):
        assert chans[name]["derived"] is True, name
        assert chans[name]["source_name"] == "vtas, h; ISA temperature at h", name
    assert "sat" not in chans and chans["theta"]["derived"] is False
    with catalog.session() as s:
        warns = s.scalars(
            select(CheckResult).where(
                CheckResult.record_id == rec, CheckResult.name == "air_data_temperature"
            )
        ).all()
        assert [w.verdict for w in warns] == ["warn"]  # the ISA day is an assumption
    (df,) = catalog.read_channels(rec, ["qbar", "de"]).values()
    np.testing.assert_allclose(df["qbar"].to_numpy(), sp_res.true["qbar"], rtol=1e-3)
    np.testing.assert_allclose(df["de"].to_numpy(), sp_res.true["de"], atol=1e-5)  # canonical

    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "type=short_period",
                             "--fix", f"CLq={aero.CLq},Cmadot={aero.Cmadot},CD0={aero.CD0}",
                             "--json")  # fmt: skip
    assert code == 0, err
    est = json.loads(out)["estimates"]
    for k in ("CLa", "Cma", "Cmq", "Cmde"):
        assert est[k] == pytest.approx(getattr(aero, k), rel=0.10), k

    code, out, err = run_cli(capsys, "analyze", "polar", "-m", "type=roller_coaster", "--json")
    assert code == 0, err
    (band,) = json.loads(out)["bands"]
    assert abs(band["cd0"] / rc.cd0 - 1) < 0.03
    assert abs(band["k"] / rc.k - 1) < 0.05
