"""Aero database benchmark: the demo's clean sorties through the product path, the built
database against the simulator's truth (issue 19's first done-when).

Steps: fly the clean legs of the demo sorties FTL-001 and FTJ-001 (``ftdb.sim.demo.plans``:
three clean flight conditions per aircraft); ingest them (compatibility checks on); per
aircraft and clean condition run the builtin models by output error (``short_period`` on
each short-period maneuver, ``lateral`` on the condition's Dutch roll and aileron doublet
together); accept every run as a reviewer who is not its author; ``build_database``; then per
tabulated derivative and node |table - truth| / table SE (truth: ``ftdb.sim.fleet.aero_truth``
at the node's alpha and Mach), the fraction within 2, and whether every node without flight
data is the prediction. ``--quick`` flies only the build maneuvers of those legs (the same
conditions and designs); the full run flies the whole sorties.

Writes benchmarks/results/aero.json (``"quick"`` says which).

Usage: python benchmarks/aero.py [--quick] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from benchmarks._common import figure, write_results  # noqa: E402

FLIGHTS = {"FTL-001": "ftdb-light", "FTJ-001": "ftdb-jet"}
CONFIG = "clean"
REVIEWER = "aero-reviewer"
QUICK_KINDS = ("short_period_3211", "short_period_doublet", "aileron_doublet", "dutch_roll")
LATERAL = ("dutch_roll", "aileron_roll")


def fly(root: Path, quick: bool) -> dict[str, float]:
    """Write the aircraft files and the two sorties (in parallel); seconds per flight."""
    from ftdb.sim import demo

    demo.write_aircraft(root)
    jobs = [j for j in demo.flight_jobs(root) if j.plan.name in FLIGHTS]
    if quick:
        jobs = [replace(j, plan=replace(j.plan, legs=tuple(
            replace(leg, maneuvers=tuple(k for k in leg.maneuvers if k in QUICK_KINDS))
            for leg in j.plan.legs if leg.config == CONFIG))) for j in jobs]  # fmt: skip
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        return {f.name: f.simulate_s for f in pool.map(demo.write_flight, jobs)}


def plan_runs(cat: Any, aircraft: str) -> list[tuple[str, list[int], float]]:
    """(model, maneuver ids, Mach) per run: each short-period maneuver alone, the lateral
    maneuvers of a condition together."""
    from ftdb.query import ManeuverFilter, query_maneuvers

    df = query_maneuvers(cat, ManeuverFilter(aircraft=aircraft, type=["short_period", *LATERAL]),
                         with_runs=False)  # fmt: skip
    df = df[df["configuration"] == CONFIG]
    runs: list[tuple[str, list[int], float]] = []
    for _, r in df[df["type"] == "short_period"].iterrows():
        runs.append(("short_period", [int(r["id"])], float(r["mach"])))
    lat = df[df["type"].isin(LATERAL)]
    for mach, group in lat.groupby(lat["mach"].round(2)):
        runs.append(("lateral", [int(i) for i in group["id"]], float(mach)))
    return runs


def cpu_seconds() -> float:
    """User + system CPU time [s] of this process and its finished worker processes."""
    import resource

    me, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def analyse(settings: Any, job: tuple[str, str, list[int], float]) -> tuple[int | None, Any]:
    """One output-error run in a worker process: (run id, its warnings), or (None, the error)."""
    from analysis.jobs.derivatives import run_derivatives
    from ftdb.catalog import Catalog

    _, model, ids, _ = job
    cat = Catalog(settings)
    try:
        res = run_derivatives(cat, ids, model=model, method="oe")
    except Exception as exc:  # noqa: BLE001 - reported, the benchmark goes on
        return None, str(exc)
    finally:
        cat.close()
    return res.run_id, list(res.warnings)


def flight_conditions(tables: Any) -> list[dict[str, float]]:
    """The distinct flight conditions (mean alpha [rad], Mach) of the derivative estimates."""
    import numpy as np

    from analysis.aero.fit import condition_groups

    pts = [p for p in tables.points if p["parameter"] not in ("CD0", "k")]
    x = np.array([[p[a] for a in tables.grid.axes] for p in pts])
    groups = condition_groups(tables.grid, x)
    return [{a: round(float(x[groups == g, d].mean()), 4) for d, a in enumerate(tables.grid.axes)}
            for g in np.unique(groups)]  # fmt: skip


def run_all(root: Path, quick: bool) -> dict[str, Any]:
    """The whole path; returns what the figures need."""
    from analysis.aero.accuracy import estimate_check, truth_check
    from analysis.jobs.aero import build_database, load_database
    from ftdb.catalog import Catalog
    from ftdb.reviews import add_review
    from ftdb.settings import load_settings
    from ftdb.sim.fleet import aero_truth
    from ftdb.users import add_user
    from ingest.pipeline import ingest_paths

    t0 = time.perf_counter()
    sim_s = fly(root, quick)
    t_fly = time.perf_counter()
    cat = Catalog(load_settings(url=f"sqlite:///{(root / 'catalog.db').as_posix()}",
                                data=(root / "store").as_posix()))  # fmt: skip
    cat.init()
    for f in sorted((root / "aircraft").glob("*.toml")):
        cat.add_aircraft_file(f, replace=True)
    results = ingest_paths(cat, sorted((root / "flights").glob("*.csv")),
                           config={"compat": "on"})  # fmt: skip
    failed = [r.error for r in results if r.status != "ingested"]
    if failed:
        raise RuntimeError(f"ingest failed: {failed}")
    t_ingest = time.perf_counter()
    add_user(cat, REVIEWER, "reviewer")
    out: dict[str, Any] = {"aircraft": {}, "simulate_s": sim_s}
    planned = {ac: plan_runs(cat, ac) for ac in FLIGHTS.values()}
    jobs = [(ac, model, ids, mach) for ac, items in planned.items() for model, ids, mach in items]
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        done = list(pool.map(analyse, [cat.settings] * len(jobs), jobs))
    for aircraft in FLIGHTS.values():
        runs, failures = [], []
        for (ac, model, ids, mach), (run_id, outcome) in zip(jobs, done, strict=True):
            if ac != aircraft:
                continue
            if run_id is None:
                failures.append(f"{model} {ids}: {outcome}")
                continue
            add_review(cat, run_id, "accepted", "aero benchmark", user=REVIEWER)
            runs.append({"run": run_id, "model": model, "maneuvers": ids, "mach": mach,
                         "warnings": outcome})  # fmt: skip
        summary = build_database(cat, aircraft, configuration=CONFIG)
        _, tables = load_database(cat, aircraft, configuration=CONFIG)

        def truth(_ac: str = aircraft, **cond: float) -> dict[str, float]:
            return aero_truth(_ac, CONFIG, **cond)

        check = truth_check(tables, truth)
        conditions = flight_conditions(tables)
        out["aircraft"][aircraft] = {
            "runs": runs, "failures": failures, "conditions": conditions,
            "warnings": summary["warnings"], "check": check,
            "estimates": estimate_check(tables.points, truth, tables.grid.axes),
            "diagnostics": tables.settings.get("diagnostics", {}),
        }  # fmt: skip
    cat.close()
    out["timings"] = {"fly_s": t_fly - t0, "ingest_s": t_ingest - t_fly,
                      "analyse_build_s": time.perf_counter() - t_ingest,
                      "total_s": time.perf_counter() - t0, "cpu_s": cpu_seconds()}  # fmt: skip
    return out


def figures_for(res: dict[str, Any], quick: bool) -> list[dict[str, Any]]:
    """The done-when figures per aircraft and over both."""
    figs: list[dict[str, Any]] = []
    n_f = n_w = n_p = n_e = 0
    for ac, d in res["aircraft"].items():
        c = d["check"]
        short = ac.removeprefix("ftdb-")
        worst = {n: round(v["max_abs_z"], 2) for n, v in c["coefficients"].items() if v["n"]}
        figs.append(figure(f"aero_{short}_conditions", float(len(d["conditions"])), "conditions",
                           None, ">= 3", len(d["conditions"]) >= 3,
                           conditions=d["conditions"]))  # fmt: skip
        figs.append(figure(f"aero_{short}_within_2se", c["fraction_within"], "fraction", None,
                           "1.0 (every node with flight data within 2 table SE of truth)",
                           c["n_within"] == c["n_flight_nodes"] and c["n_flight_nodes"] > 0,
                           nodes=c["n_flight_nodes"], rms_z=c["rms_z"], max_abs_z=worst,
                           estimates=d["estimates"], failures=d["failures"],
                           diagnostics=d["diagnostics"]))  # fmt: skip
        figs.append(figure(f"aero_{short}_prior_where_no_data",
                           c["n_prior_equal"] / c["n_prior_nodes"] if c["n_prior_nodes"] else 1.0,
                           "fraction", None, "1.0 (equal to the prediction)",
                           c["n_prior_equal"] == c["n_prior_nodes"],
                           nodes=c["n_prior_nodes"]))  # fmt: skip
        n_f, n_w = n_f + c["n_flight_nodes"], n_w + c["n_within"]
        n_p, n_e = n_p + c["n_prior_nodes"], n_e + c["n_prior_equal"]
    figs.append(figure("aero_within_2se", n_w / n_f if n_f else 0.0, "fraction", None, "1.0",
                       n_w == n_f and n_f > 0, nodes=n_f))  # fmt: skip
    limit = 60.0 if quick else 600.0
    figs.append(figure("aero_wall" + ("_quick" if quick else ""), res["timings"]["total_s"], "s",
                       None, f"< {limit:g} s", res["timings"]["total_s"] < limit,
                       timings=res["timings"], load_1min=res.get("load_1min")))  # fmt: skip
    return figs


def main() -> None:
    """Run the benchmark and write its results file."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only the build maneuvers")
    ap.add_argument("--keep", type=Path, help="work in DIR and keep it (default: a temp dir)")
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    load = os.getloadavg()[0]
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
        res = run_all(args.keep, args.quick)
    else:
        with tempfile.TemporaryDirectory(prefix="ftdb-aero-") as tmp:
            res = run_all(Path(tmp), args.quick)
    res["load_1min"] = [load, os.getloadavg()[0]]
    write_results("aero", figures_for(res, args.quick), quick=args.quick)


if __name__ == "__main__":
    main()
