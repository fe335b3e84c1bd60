"""Derivative estimates of the product path against the simulator's truth (issue 19).

Flies demo sorties (ftdb.sim, demo sensors with their biases, scale factors and noise, calm
air, constant wind) of ftdb-light and ftdb-jet at three clean flight conditions each, a
3-2-1-1 short period, a rudder-doublet Dutch roll and an aileron doublet at each; writes them
as the demo's CSV files, ingests them (``ingest_paths`` with compatibility checks, as ``ftdb
ingest``) and runs the derivatives job (output error, built-in models, default options, as
``ftdb analyze``) on every short period, and on the Dutch roll and aileron doublet of each
condition together (one lateral run per condition: a rudder-only Dutch roll cannot separate
Clb from Clp or Cnb from Cnp, their correlation is 1.000 on the light aircraft). For every
estimated derivative: z = (estimate - truth) / reported SE, truth = the simulator's terms of
the maneuver's configuration (constant in the linear aero model, so the maneuver's condition
does not change it).

Baseline, the same data in the same run: the job as before issue 19 (CLq, CLadot, CD0, CDa,
CYp, CYda left out, Cmadot fixed at the prediction without its uncertainty, the terms of a
still aileron estimated from its noise), each maneuver alone, the Dutch roll without the
aileron doublet. The mass of both is the maneuver's (the old job took the configuration's
take-off mass; that part of the fix is not in the baseline). ``dutch_roll_alone_detail``: the
new job on the Dutch roll alone (the lateral runs of this benchmark before the joint ones).

Figures per aircraft: the fraction of |z| <= 2 (target 1: every derivative within 2 SE), the
largest |z| and the median |z|; the lateral fraction of the joint runs beside the Dutch roll
alone; the lateral runs again by filter error (``method="fem"``: process noise takes up the
control-position noise and the small data errors that output error leaves in the estimates),
beside output error. ``detail`` holds every z. ``--quick``: ftdb-light only, two conditions.
The derivative runs go to 2 worker processes (the same numbers as one after the other).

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

MANEUVERS = ("short_period_3211", "dutch_roll", "aileron_doublet")
MODEL = {"short_period": "short_period", "dutch_roll": "lateral", "aileron_roll": "lateral"}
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


def runs(cat, truth, variant: str) -> list[tuple[list[int], str, dict[str, Any]]]:
    """(maneuver ids, model, truth maneuver) of every run of a variant: "new" (one lateral run
    per leg over its Dutch roll and aileron doublet), "alone" (the Dutch roll alone) or
    "baseline" (every maneuver alone)."""
    from ftdb.query import query_maneuvers

    mans = query_maneuvers(cat, with_runs=False).sort_values("t_start")
    out: list[tuple[list[int], str, dict[str, Any]]] = []
    for flight, grp in mans.groupby("sortie"):
        lateral: dict[int, list[tuple[int, dict[str, Any]]]] = {}
        for (_, m), tm in zip(grp.iterrows(), truth[flight]["maneuvers"], strict=True):
            model = MODEL.get(m["type"])
            if model == "lateral" and variant == "new":
                lateral.setdefault(tm["leg"], []).append((int(m["id"]), tm))
            elif m["type"] == "dutch_roll" or (variant != "alone" and model == "short_period"):
                out.append(([int(m["id"])], model, tm))
        for pairs in lateral.values():
            out.append(([i for i, _ in pairs], "lateral", pairs[0][1]))
    return out


def _estimate(settings: Any, ids: list[int], model: str, method: str, kw: dict[str, Any]):
    """One derivatives run in a worker process: (estimates, standard errors)."""
    from analysis.jobs.derivatives import run_derivatives
    from ftdb.catalog import Catalog

    cat = Catalog(settings)
    try:
        res = run_derivatives(cat, ids, model=model, method=method, store_series=False, **kw)
    finally:
        cat.close()
    return res.estimates, res.std_errors


def zs_all(cat, truth, cases: list[tuple[str, str]]) -> list[list[dict[str, Any]]]:
    """``zs`` of every (variant, method) of ``cases``, their runs on 2 worker processes (the
    longest, filter error, first); the same numbers as one after the other."""
    import os
    from concurrent.futures import ProcessPoolExecutor

    tasks = [(c, ids, model, tm) for c, (variant, method) in enumerate(cases)
             for ids, model, tm in runs(cat, truth, variant)
             if method == "oe" or model == "lateral"]  # fmt: skip
    order = sorted(range(len(tasks)), key=lambda i: cases[tasks[i][0]][1] == "oe")
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        futs = {i: pool.submit(_estimate, cat.settings, tasks[i][1], tasks[i][2],
                               cases[tasks[i][0]][1],
                               BASELINE[tasks[i][2]] if cases[tasks[i][0]][0] == "baseline"
                               else {}) for i in order}  # fmt: skip
        done = {i: f.result() for i, f in futs.items()}
    out: list[list[dict[str, Any]]] = [[] for _ in cases]
    for i, (c, ids, model, tm) in enumerate(tasks):
        out[c] += rows_of(truth, ids, model, tm, *done[i])
    return out


def rows_of(truth, ids, model, tm, estimates, std_errors) -> list[dict[str, Any]]:
    """One row per estimated derivative of a run with its z against the simulator's truth."""
    tr = next(t for t in truth.values() if tm in t["maneuvers"])
    terms = tr["aero"][tm["config"]]
    rows = []
    for k, v in estimates.items():
        if k in terms and k not in CONSTANT:
            se = std_errors[k]
            rows.append({"aircraft": tr["aircraft"], "vtas": tm["flight_condition"]["vtas"],
                         "model": model, "maneuvers": len(ids), "parameter": k,
                         "estimate": v, "truth": terms[k], "std_error": se,
                         "z": (v - terms[k]) / se})  # fmt: skip
    return rows


def figures(quick: bool, root: Path):
    cat, truth = build(root, quick)
    # one row per estimated derivative of every run of a variant (see ``runs``) by a method
    # (not output error: the lateral runs only)
    new, old, alone, fem, fem_alone = zs_all(
        cat,
        truth,
        [("new", "oe"), ("baseline", "oe"), ("alone", "oe"), ("new", "fem"), ("alone", "fem")],
    )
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
        za = np.abs([r["z"] for r in alone if r["aircraft"] == ac])
        zl = np.abs([r["z"] for r in new if r["aircraft"] == ac and r["model"] == "lateral"])
        figs.append(figure(f"{ac} lateral fraction within 2 SE, Dutch roll + aileron doublet "
                           "(baseline: Dutch roll alone)", float(np.mean(zl <= 2)), "1",
                           float(np.mean(za <= 2)), "1.0", bool(np.all(zl <= 2)),
                           n=int(zl.size), n_baseline=int(za.size)))  # fmt: skip
        for rows, base, what in ((fem, zl, "Dutch roll + aileron doublet"),
                                 (fem_alone, za, "Dutch roll alone")):  # fmt: skip
            zf = np.abs([r["z"] for r in rows if r["aircraft"] == ac])
            figs.append(figure(f"{ac} lateral fraction within 2 SE, filter error, {what} "
                               "(baseline: output error)", float(np.mean(zf <= 2)), "1",
                               float(np.mean(base <= 2)), "1.0", bool(np.all(zf <= 2)),
                               n=int(zf.size), largest=float(zf.max())))  # fmt: skip
    cat.close()
    return figs, {"detail": new, "baseline_detail": old, "dutch_roll_alone_detail": alone,
                  "filter_error_detail": fem, "filter_error_alone_detail": fem_alone}  # fmt: skip


if __name__ == "__main__":
    run_group("estimation_truth", figures, __doc__, scratch="ftdb-estimation-truth-",
              quick_help="ftdb-light only, two flight conditions")  # fmt: skip
