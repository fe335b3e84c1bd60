"""Segmentation benchmark: maneuver detection time per hour of 100-Hz data, for a 1-hour and a
4-hour record, beside the time to read the same channels back from the store.

Records (built in memory, written to a throwaway SQLite catalog and store, 100 Hz):

* ``sortie_calm``: a light-aircraft sortie with all 11 maneuver types in calm air, and
  ``sortie_turbulent``: a jet sortie with the same maneuvers in 1 m/s Dryden turbulence
  (``ftdb.sim.fly_sortie``, demo sensor errors; about 14 minutes each; ``--quick``: 5 types,
  about 6 minutes), flown once and tiled to the record length. The simulation's maneuver
  list, tiled alike, scores the detections (found / extent within 1 s / type / false), a
  check that the speed did not cost accuracy.
* ``ingest_flight``: the kinematic channels and control sines of the ingest benchmark's
  generated flight (``benchmarks/ingest.py``): controls that never stop moving, so every
  edge starts an input cluster that is then rejected, the worst case for event detection.

For each record: ``segment()`` on the channels as ``ftdb maneuvers detect`` reads them (CPU
time ``time.process_time()`` and wall time, medians over ``--runs``), the baseline is reading
those channels of the record from the store (``ingest.segmentation.step.read_record``, same
medians), and ``detect_record`` end to end (read, segment, store the maneuvers) once.
Figures: CPU per hour of data for each length (target <= 2 s/h: under a tenth of the 21 s
wall time of ingesting a 1-hour 220-channel CSV in benchmarks/results/ingest.json, so that
the post-ingest step stays a small part of ingest, which may take 1.5x its floor), and the
4-hour per-hour time over the 1-hour one (target <= 1.3: linear in duration).
``--quick``: 15-minute and 1-hour records (the same 4x ratio), fewer runs.

Usage: python benchmarks/segmentation.py [--quick] [--runs N]

Writes benchmarks/results/segmentation.json (``--quick``: segmentation_quick.json).
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import _common  # noqa: E402
from benchmarks._common import figure, write_results  # noqa: E402
from ftdb.catalog import Catalog  # noqa: E402
from ftdb.settings import load_settings  # noqa: E402
from ingest.segmentation.segment import segment  # noqa: E402
from ingest.segmentation.step import READ_CHANNELS, detect_record, read_record  # noqa: E402

RATE = 100.0  # Hz
TARGET_PER_HOUR = 2.0  # s CPU per hour of 100-Hz data
TARGET_SCALING = 1.3  # 4-h per-hour time / 1-h per-hour time
TOL = 1.0  # s on start and end, as in the tests
ALL = ("short_period_3211", "short_period_doublet", "phugoid", "aileron_doublet",
       "bank_to_bank", "dutch_roll", "multisine", "roller_coaster", "windup_turn", "slowdown",
       "level_accel_decel")  # fmt: skip
QUICK = ("short_period_3211", "aileron_doublet", "dutch_roll", "roller_coaster", "slowdown")
AIRCRAFT = {
    "ftdb-light": {"geometry": {"s": 16.2, "b": 10.9, "cbar": 1.49}, "mass": 1202.0},
    "ftdb-jet": {"geometry": {"s": 21.4, "b": 10.4, "cbar": 2.2}, "mass": 5897.0},
}

Truth = list[tuple[float, float, str]]


# ------------------------------------------------------------------------------ records


def _sortie(
    turbulent: bool, kinds: tuple[str, ...] = ALL
) -> tuple[np.ndarray, dict[str, np.ndarray], Truth]:
    """One simulated sortie at 100 Hz: (t, canonical SI channels, truth maneuvers)."""
    from ftdb.sim import Leg, SortiePlan, demo_sensors, fly_sortie
    from ftdb.sim.sensors import FAST_CHANNELS, RateGroup

    name = "ftdb-jet" if turbulent else "ftdb-light"
    sensors = demo_sensors(name)
    groups = tuple(g for g in sensors.groups if g.name != "fast")
    sensors = replace(sensors, groups=(RateGroup("fast", RATE, FAST_CHANNELS), *groups))
    if turbulent:
        plan = SortiePlan("SEG-TURB", (Leg(6000.0, 190.0, "clean", kinds),), wind=(-5.0, 4.0, 0.0))
        res = fly_sortie(name, plan, seed=12, turbulence=1.0, sensors=sensors, dt=0.01, rate=RATE)
    else:
        plan = SortiePlan("SEG-CALM", (Leg(1500.0, 60.0, "clean", kinds),), wind=(3.0, -2.0, 0.0))
        res = fly_sortie(name, plan, seed=11, sensors=sensors, dt=0.01, rate=RATE)
    t, ch = res.measured["fast"]
    truth = [(m.t_start, m.t_end, m.maneuver_type) for m in res.maneuvers]
    return np.asarray(t, dtype=np.float64), {k: np.asarray(v) for k, v in ch.items()}, truth


def _ingest_tile() -> tuple[np.ndarray, dict[str, np.ndarray], Truth]:
    """The 60 s tile of benchmarks/ingest.py in canonical SI channels, with the air data the
    ingest derives from its pressures and temperature (no maneuver truth)."""
    import importlib.util

    from ftdb.atmosphere import air_data

    path = Path(__file__).resolve().parent / "ingest.py"
    spec = importlib.util.spec_from_file_location("bench_ingest", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    tile = mod._tile()
    ch = {c: np.asarray(tile[src]) / f for c, (src, _u, f) in mod.KIN.items()}
    for c in ("de", "da", "dr"):
        ch[c] = np.deg2rad(tile[c.upper()])
    air = air_data(tile["PS"] * 100.0, tile["QC"] * 100.0, tile["TT"] + 273.15)
    ch.update({k: v for k, v in air.items() if k != "sat"})
    return np.arange(len(ch["de"])) / mod.FAST_RATE, ch, []


def tiled(
    base: tuple[np.ndarray, dict[str, np.ndarray], Truth], hours: float
) -> tuple[np.ndarray, dict[str, np.ndarray], Truth]:
    """The base record repeated to ``hours`` (time continued, truth shifted alike; a maneuver
    cut by the record end is left out of the truth and of the scoring)."""
    t0, ch0, truth0 = base
    dt = 1.0 / RATE
    n = int(round(hours * 3600.0 * RATE))
    reps = -(-n // len(t0))
    span = len(t0) * dt
    t = np.arange(n) * dt
    ch = {k: np.tile(v, reps)[:n] for k, v in ch0.items()}
    truth = [(a + r * span, min(b + r * span, t[-1]), ty if b + r * span <= t[-1] else "cut")
             for r in range(reps) for a, b, ty in truth0 if a + r * span < t[-1]]  # fmt: skip
    return t, ch, truth


def score(truth: Truth, maneuvers: Any) -> dict[str, float]:
    """Found / extent within TOL / type-right fractions of the truth, and the false fraction."""
    cut = [(a, b) for a, b, ty in truth if ty == "cut"]
    truth = [x for x in truth if x[2] != "cut"]
    det = [d for d in maneuvers if not any(d.t_start < b and d.t_end > a for a, b in cut)]
    if not truth:
        return {"detected": float(len(det))}
    used: set[int] = set()
    found = ext = cls = 0
    for a, b, ty in truth:
        js = [j for j, d in enumerate(det) if j not in used and d.t_start < b and d.t_end > a]
        if not js:
            continue
        used.add(js[0])
        d = det[js[0]]
        found += 1
        ok = abs(d.t_start - a) <= TOL and abs(d.t_end - b) <= TOL
        ext += ok
        cls += ok and d.type == ty
    n = len(truth)
    false = (len(det) - len(used)) / max(len(det), 1)
    return {"truth": float(n), "found": found / n, "extent": ext / n,
            "type_right": cls / max(ext, 1), "false": false}  # fmt: skip


# ------------------------------------------------------------------------------ catalog


def store_record(cat: Catalog, aircraft: str, sortie: str, t: np.ndarray, ch: dict) -> int:
    """A record with one 100-Hz rate group in the store; returns its id."""
    with cat.session() as s:
        return _common.store_record(cat, s, aircraft, sortie, t, ch, rate=RATE).id


# ------------------------------------------------------------------------------ measuring


def timed(fn: Callable[[], Any], runs: int) -> tuple[float, float, Any]:
    """(median CPU [s], median wall [s], last result) of ``runs`` calls after one warm-up."""
    out = fn()
    cpu, wall = [], []
    for _ in range(runs):
        gc.collect()
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return statistics.median(cpu), statistics.median(wall), out


def measure(cat: Catalog, kind: str, aircraft: str, base, hours: float, runs: int) -> dict:
    """Segmentation and store-read times of one tiled record of ``hours``."""
    t, ch, truth = tiled(base, hours)
    rec_id = store_record(cat, aircraft, f"{kind}-{hours:g}h", t, ch)
    del t, ch
    gc.collect()
    names = [c for c in READ_CHANNELS if c in base[1]]
    read_cpu, read_wall, (t, ch) = timed(lambda: read_record(cat, rec_id, names), runs)
    seg_cpu, seg_wall, seg = timed(lambda: segment(t, ch), runs)
    w0 = time.perf_counter()
    detect_record(cat, rec_id, replace=True)
    detect_wall = time.perf_counter() - w0
    row = {
        "kind": kind,
        "hours": hours,
        "samples": len(t),
        "channels": len(ch),
        "segment_cpu_s": seg_cpu,
        "segment_wall_s": seg_wall,
        "read_cpu_s": read_cpu,
        "read_wall_s": read_wall,
        "detect_record_wall_s": detect_wall,
        "maneuvers": len(seg.maneuvers),
        "rejected": len(seg.rejected),
        **score(truth, seg.maneuvers),
    }
    print(
        f"  {kind} {hours:g} h: segment {seg_cpu:.3f} s CPU ({seg_cpu / hours:.3f} s/h), "
        f"read {read_cpu:.3f} s CPU, detect_record {detect_wall:.2f} s wall, "
        f"{len(seg.maneuvers)} maneuvers"
    )
    return row


def figures_of(rows: list[dict]) -> list[dict]:
    """Per-hour figures of each length and the scaling figure, per record kind."""
    figs = []
    for kind in dict.fromkeys(r["kind"] for r in rows):
        short, long_ = sorted((r for r in rows if r["kind"] == kind), key=lambda r: r["hours"])
        for r in (short, long_):
            h = r["hours"]
            per = r["segment_cpu_s"] / h
            checks = {k: r[k] for k in ("found", "extent", "type_right", "false") if k in r}
            figs.append(
                figure(
                    f"{kind} {h:g}-h record: segmentation CPU per hour of data",
                    per,
                    "s/h",
                    r["read_cpu_s"] / h,
                    f"<= {TARGET_PER_HOUR:g} s/h (baseline: reading its channels from the store)",
                    per <= TARGET_PER_HOUR,
                    wall_per_hour=r["segment_wall_s"] / h,
                    read_wall_per_hour=r["read_wall_s"] / h,
                    detect_record_wall_s=r["detect_record_wall_s"],
                    samples=r["samples"],
                    maneuvers=r["maneuvers"],
                    rejected=r["rejected"],
                    **checks,
                )
            )
        a = short["segment_cpu_s"] / short["hours"]
        b = long_["segment_cpu_s"] / long_["hours"]
        figs.append(
            figure(
                f"{kind}: {long_['hours']:g}-h per-hour CPU over {short['hours']:g}-h per-hour",
                b,
                "s/h",
                a,
                f"ratio <= {TARGET_SCALING:g}",
                b <= TARGET_SCALING * a,
                wall_ratio=(long_["segment_wall_s"] / long_["hours"])
                / (short["segment_wall_s"] / short["hours"]),
            )
        )
    return figs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="15-minute and 1-hour records")
    ap.add_argument("--runs", type=int, default=None, help="timed runs per figure")
    args = ap.parse_args()
    hours = (0.25, 1.0) if args.quick else (1.0, 4.0)
    runs = args.runs or (3 if args.quick else 5)
    w_start = time.perf_counter()
    print("flying the sorties (100 Hz) ...")
    kinds = QUICK if args.quick else ALL
    bases = {
        "sortie_calm": ("ftdb-light", _sortie(turbulent=False, kinds=kinds)),
        "sortie_turbulent": ("ftdb-jet", _sortie(turbulent=True, kinds=kinds)),
        "ingest_flight": ("ftdb-light", _ingest_tile()),
    }
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cat = Catalog(load_settings(url=f"sqlite:///{tmp}/seg.db", data=str(Path(tmp) / "data")))
        cat.init()
        for name, a in AIRCRAFT.items():
            cfg = {"name": "clean", "flaps_deg": 0.0, "gear": "up", "mass": a["mass"]}
            cat.add_aircraft({"name": name, "geometry": a["geometry"], "configurations": [cfg]})
        for kind, (aircraft, base) in bases.items():
            for h in hours:
                rows.append(measure(cat, kind, aircraft, base, h, runs))
        cat.close()
    figs = figures_of(rows)
    write_results(
        "segmentation_quick" if args.quick else "segmentation",
        figs,
        benchmark="segmentation",
        mode="quick" if args.quick else "full",
        hours=list(hours),
        rate_hz=RATE,
        runs=runs,
        records=rows,
        elapsed_s=round(time.perf_counter() - w_start, 1),
        machine={
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_1min": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else math.nan,
        },  # fmt: skip
    )


if __name__ == "__main__":
    main()
