"""Test data for the ingest tests: a simulated flight written as a demo-style CSV.

Kinematics from ``ingest.compatibility.synthetic.kinematic_flight`` (known sensor errors,
seeded noise), air data from the ISA (docs/domain.md sec. 3), written in flight-test units
(hPa, degC, deg, deg/s, g) with a units row; the total temperature is a 10 Hz channel in a
100 Hz file (blank between its samples). ``PROFILE`` maps it to canonical names.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ftdb import atmosphere as isa
from ingest.compatibility import SensorGeometry
from ingest.compatibility.synthetic import kinematic_flight

ALPHA_VANE_POS = (3.5, 0.0, -0.4)
BETA_VANE_POS = (3.5, 0.0, -0.4)

PROFILE = """
name = "test-flight"
version = "1"
description = "simulated test flight in flight-test units"
[time]
channel = "TIME"
format = "s"
[channels]
PS = { to = "ps", unit = "hPa" }
QC = { to = "qc", unit = "hPa" }
TT = { to = "tt", unit = "degC" }
AOA = { to = "alpha_vane", unit = "deg" }
AOS = { to = "beta_vane", unit = "deg" }
P = { to = "p", unit = "deg/s" }
Q = { to = "q", unit = "deg/s" }
R = { to = "r", unit = "deg/s" }
AX = { to = "ax", unit = "g" }
AY = { to = "ay", unit = "g" }
AZ = { to = "az", unit = "g" }
PHI = { to = "phi", unit = "deg" }
THETA = { to = "theta", unit = "deg" }
PSI = { to = "psi", unit = "deg" }
VN = { to = "vn", unit = "m/s" }
VE = { to = "ve", unit = "m/s" }
VD = { to = "vd", unit = "m/s" }
ELEV = { to = "de", unit = "deg", sign = -1 }
[positions]
alpha_vane = [3.5, 0.0, -0.4]
beta_vane = [3.5, 0.0, -0.4]
"""

UNITS = {
    "TIME": "s",
    "PS": "hPa",
    "QC": "hPa",
    "TT": "degC",
    "AOA": "deg",
    "AOS": "deg",
    "P": "deg/s",
    "Q": "deg/s",
    "R": "deg/s",
    "AX": "g",
    "AY": "g",
    "AZ": "g",
    "PHI": "deg",
    "THETA": "deg",
    "PSI": "deg",
    "VN": "m/s",
    "VE": "m/s",
    "VD": "m/s",
    "ELEV": "deg",
    "BUS_V": "V",
    "COUNTER": "cnt",
}


# Compatibility parameter -> (sensor channel, error attribute) of the simulations' sensor errors
# (the demo truth file and ftdb.sim's SensorModel).
COMPAT_PARAM_SOURCE = {
    "ax_bias": ("ax", "bias"), "ay_bias": ("ay", "bias"), "az_bias": ("az", "bias"),
    "p_bias": ("p", "bias"), "q_bias": ("q", "bias"), "r_bias": ("r", "bias"),
    "alpha_bias": ("alpha_vane", "bias"), "alpha_scale": ("alpha_vane", "scale"),
    "beta_bias": ("beta_vane", "bias"), "beta_scale": ("beta_vane", "scale"),
    "vtas_bias": ("vtas", "bias"), "vtas_scale": ("vtas", "scale"),
    "phi_bias": ("phi", "bias"), "theta_bias": ("theta", "bias"), "psi_bias": ("psi", "bias"),
}  # fmt: skip


def simulate(duration: float = 60.0, rate: float = 100.0, seed: int = 0, errors=None, noise=None):
    """Truth (SI, canonical names) and the measured table in source units."""
    geom = SensorGeometry(alpha_vane=ALPHA_VANE_POS, beta_vane=BETA_VANE_POS)
    fl = kinematic_flight(
        duration=duration, rate=rate, seed=seed, geometry=geom, errors=errors or {}, noise=noise
    )
    m = fl.measured
    n = fl.t.size
    h = fl.true["h"] if "h" in fl.true else m["h"]
    vtas = fl.true["vtas"]
    t_static = isa.temperature(h)
    ps = isa.pressure(h)
    mach = vtas / isa.speed_of_sound(t_static)
    qc = isa.impact_pressure(mach, ps)
    tt = isa.total_temperature(t_static, mach)
    rng = np.random.default_rng(seed + 100)
    de = 0.02 * np.sin(2 * np.pi * 0.3 * fl.t)
    d = 180.0 / math.pi
    tt_col = np.full(n, np.nan)
    tt_col[::10] = tt[::10] - 273.15
    table = {
        "TIME": fl.t,
        "PS": ps / 100.0,
        "QC": qc / 100.0,
        "TT": tt_col,
        "AOA": m["alpha_vane"] * d,
        "AOS": m["beta_vane"] * d,
        "P": m["p"] * d,
        "Q": m["q"] * d,
        "R": m["r"] * d,
        "AX": m["ax"] / 9.80665,
        "AY": m["ay"] / 9.80665,
        "AZ": m["az"] / 9.80665,
        "PHI": m["phi"] * d,
        "THETA": m["theta"] * d,
        "PSI": m["psi"] * d,
        "VN": m["vn"],
        "VE": m["ve"],
        "VD": m["vd"],
        "ELEV": -de * d,
        "BUS_V": 28.0 + 0.05 * rng.standard_normal(n),
        "COUNTER": np.arange(n, dtype=float),
    }
    truth = {
        "t": fl.t,
        "ps": ps,
        "qc": qc,
        "tt": tt,
        "h": h,
        "mach": mach,
        "vtas": vtas,
        "alpha": fl.true["alpha"],
        "beta": fl.true["beta"],
        "de": de,
        "sat": t_static,
        "measured": m,
    }
    return truth, table


def write_csv(path: Path, table: dict[str, np.ndarray], units: dict[str, str] | None = None):
    """Header row of names, a units row, then rows (%.10g; NaN as a blank cell)."""
    units = units or UNITS
    names = list(table)
    df = pd.DataFrame(table)
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(names) + "\n")
        fh.write(",".join(units.get(n, "") for n in names) + "\n")
        df.to_csv(fh, header=False, index=False, float_format="%.10g", na_rep="")
    return path


def write_flight(folder: Path, name: str = "flight", **kw) -> tuple[Path, Path, dict]:
    """Write ``<name>.csv`` and ``profile.toml`` into folder; returns (csv, profile, truth)."""
    folder.mkdir(parents=True, exist_ok=True)
    truth, table = simulate(**kw)
    csv = write_csv(folder / f"{name}.csv", table)
    prof = folder / "profile.toml"
    prof.write_text(PROFILE, encoding="utf-8")
    return csv, prof, truth


AIRCRAFT = {
    "name": "test-ac",
    "type": "test aircraft",
    "geometry": {"s": 16.2, "b": 10.9, "cbar": 1.49},
    "configurations": [{"name": "clean", "flaps_deg": 0.0, "gear": "up", "mass": 1000.0}],
}


def snapshot(catalog) -> dict:
    """Row counts of the ingest tables and every file under the store root."""
    from sqlalchemy import func, select

    from ftdb.models import Channel, CheckResult, Flight, Maneuver, Record, RecordFile

    with catalog.session() as s:
        counts = {
            m.__tablename__: s.scalar(select(func.count()).select_from(m))
            for m in (Record, RecordFile, Channel, CheckResult, Flight, Maneuver)
        }
    root = Path(catalog.store.root)
    files = sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())
    return {"counts": counts, "files": files}
