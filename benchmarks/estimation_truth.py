"""Derivative estimates of the product path against the simulator's truth (issue 19).

Flies demo sorties (ftdb.sim, demo sensors with their biases, scale factors and noise, calm
air, constant wind) of ftdb-light and ftdb-jet at three clean flight conditions each, a
3-2-1-1 short period and a rudder-doublet Dutch roll at each; writes them as the demo's CSV
files, ingests them (``ingest_paths`` with compatibility checks, as ``ftdb ingest``) and runs
the derivatives job (output error, built-in models, default options, as ``ftdb analyze``) on
every maneuver. For every estimated derivative: z = (estimate - truth) / reported SE, truth =
the simulator's terms of the maneuver's configuration (constant in the linear aero model, so
the maneuver's condition does not change it).

Baseline, the same data in the same run: the job as before issue 19 (CLq, CLadot, CD0, CDa,
CYp, CYda left out, Cmadot fixed at the prediction without its uncertainty, the terms of a
still aileron estimated from its noise). The mass of both is the maneuver's (the old job took
the configuration's take-off mass; that part of the fix is not in the baseline).

Figures per aircraft: the fraction of |z| <= 2 (target 1: every derivative within 2 SE), the
largest |z| and the median |z|. ``detail`` holds every z. ``--quick``: ftdb-light only, two
conditions.

Run: ``python benchmarks/estimation_truth.py [--quick]``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._common import figure, run_group  # noqa: E402

MANEUVERS = ("short_period_3211", "dutch_roll")
MODEL = {"short_period": "short_period", "dutch_roll": "lateral"}
# the job before issue 19, per model (see the module docstring)
BASELINE = {
    "short_period": {"absent": ("CLq", "CLadot", "CD0", "CDa"), "predicted_fixed": ("Cmadot",),
                     "force": True},
    "lateral": {"absent": ("CYp", "CYda", "CY0"), "predicted_fixed": (), "force": True},
}  # fmt: skip
CONSTANT = ("CL0", "CD0", "Cm0", "CY0", "Cl0", "Cn0")


def plans(quick: bool) -> list[tuple[str, Any]]:
    """(aircraft, SortiePlan) of the benchmark sorties."""
    from ftdb.sim.sortie import Leg, SortiePlan

    light = [(1500.0, 66.0), (1500.0, 60.0), (2000.0, 52.0)]
    jet = [(6000.0, 190.0), (7500.0, 200.0), (5000.0, 160.0)]
    out = [
        (
            "ftdb-light",
            SortiePlan(
                "ET-L",
                tuple(Leg(h, v, "clean", MANEUVERS) for h, v in light[: 2 if quick else 3]),
                wind=(3.0, -2.0, 0.0),
                crew=("A. Pilot",),
                notes="bench",
            ),
        )
    ]
    if not quick:
        out.append(("ftdb-jet", SortiePlan("ET-J", tuple(Leg(h, v, "clean", MANEUVERS)
                                                        for h, v in jet),
                                           wind=(-6.0, 5.0, 0.0), crew=("A. Pilot",),
                                           notes="bench")))  # fmt: skip
    return out


def build(root: Path, quick: bool):
    """Write, ingest; returns (catalog, truth per flight)."""
    from ftdb.catalog import Catalog
    from ftdb.settings import load_settings
    from ftdb.sim import demo as sim_demo
    from ftdb.sim.definition import aircraft_toml
    from ftdb.sim.fleet import AIRCRAFT as FLEET
    from ingest.pipeline import ingest_paths

    for sub in ("aircraft", "flights", "truth"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    ps = plans(quick)
    cat = Catalog(load_settings(url=f"sqlite:///{(root / 'catalog.db').as_posix()}",
                                data=(root / "store").as_posix()))  # fmt: skip
    cat.init()
    for i, (name, plan) in enumerate(ps):
        path = root / "aircraft" / f"{name}.toml"
        path.write_text(aircraft_toml(FLEET[name], sim_demo.sensor_positions(name)))
        cat.add_aircraft_file(path, replace=True)
        sim_demo.write_flight(sim_demo.FlightJob(root, i, name, plan, None, 19))
    res = ingest_paths(cat, [root / "flights"], config={"compat": "on"})
    bad = [r.error for r in res if r.status != "ingested"]
    if bad:
        raise RuntimeError(f"ingest failed: {bad}")
    truth = {p.name.split(".")[0]: json.loads(p.read_text())
             for p in (root / "truth").glob("*.truth.json")}  # fmt: skip
    return cat, truth


def zs(cat, truth, baseline: bool) -> list[dict[str, Any]]:
    """One row per estimated derivative of every maneuver's run."""
    from analysis.jobs.derivatives import run_derivatives
    from ftdb.query import query_maneuvers

    mans = query_maneuvers(cat, with_runs=False).sort_values("t_start")
    rows = []
    for flight, grp in mans.groupby("sortie"):
        tr = truth[flight]
        for (_, m), tm in zip(grp.iterrows(), tr["maneuvers"], strict=True):
            model = MODEL.get(m["type"])
            if model is None:
                continue
            kw = BASELINE[model] if baseline else {}
            res = run_derivatives(cat, [int(m["id"])], model=model, method="oe",
                                  store_series=False, **kw)  # fmt: skip
            terms = tr["aero"][tm["config"]]
            for k, v in res.estimates.items():
                if k in terms and k not in CONSTANT:
                    se = res.std_errors[k]
                    rows.append({"aircraft": tr["aircraft"], "vtas": tm["flight_condition"]["vtas"],
                                 "model": model, "parameter": k, "estimate": v,
                                 "truth": terms[k], "std_error": se,
                                 "z": (v - terms[k]) / se})  # fmt: skip
    return rows


def figures(quick: bool, root: Path):
    cat, truth = build(root, quick)
    new, old = zs(cat, truth, False), zs(cat, truth, True)
    figs = []
    for ac in sorted({r["aircraft"] for r in new}):
        zn = np.abs([r["z"] for r in new if r["aircraft"] == ac])
        zo = np.abs([r["z"] for r in old if r["aircraft"] == ac])
        frac_n, frac_o = float(np.mean(zn <= 2)), float(np.mean(zo <= 2))
        figs += [
            figure(f"{ac} fraction of derivatives within 2 SE of truth", frac_n, "1", frac_o,
                   "1.0", frac_n >= 1.0, n=int(zn.size), n_baseline=int(zo.size)),
            figure(f"{ac} largest |z|", float(zn.max()), "SE", float(zo.max()), "<= 2",
                   float(zn.max()) <= 2.0),
            figure(f"{ac} median |z|", float(np.median(zn)), "SE", float(np.median(zo)),
                   "<= 0.67 (normal)", float(np.median(zn)) <= 0.67),
        ]  # fmt: skip
    cat.close()
    return figs, {"detail": new, "baseline_detail": old}


if __name__ == "__main__":
    run_group("estimation_truth", figures, __doc__, scratch="ftdb-estimation-truth-",
              quick_help="ftdb-light only, two flight conditions")  # fmt: skip
