"""Aero database benchmark: the demo's clean sorties through the product path, the built
database against the simulator's truth (issue 19's first done-when).

Steps: fly the clean legs of the demo sorties FTL-001 and FTJ-001 (``ftdb.sim.demo.plans``:
three clean flight conditions per aircraft); ingest them (compatibility checks on); per
aircraft and clean condition run the builtin models (``short_period`` by output error on
each short-period maneuver, ``lateral`` on the condition's Dutch roll and aileron doublet
together, by filter error and, for the baseline, by output error); accept the runs as a
reviewer who is not their author; ``build_database`` twice: the baseline with the output-error
lateral runs, then the result (those rejected, the filter-error ones accepted but their Cl0
and Cn0 rejected: ``reject_constants``); per build, tabulated derivative and node
|table - truth| / table SE (truth: ``ftdb.sim.fleet.aero_truth`` at the node's alpha and
Mach), the fraction within 2, and whether every node without flight data is the prediction.
Filter error on the lateral runs: the noise of the control-position sensors acts as process
noise and biases output error beyond its bounds (docs/models.md, "Lateral accuracy").
``--quick`` flies only FTL-001 (ftdb-light: its three clean conditions, a
short period and a lateral run at each) and only the build maneuvers of those legs (the same
conditions and designs), about 30 s of CPU; the full run flies both whole sorties.

Writes benchmarks/results/aero.json (``--quick``: aero_quick.json).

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
#: ``--quick``: the light aircraft's sortie only (its three clean conditions).
QUICK_FLIGHTS = {"FTL-001": "ftdb-light"}
CONFIG = "clean"
REVIEWER = "aero-reviewer"
QUICK_KINDS = ("short_period_3211", "short_period_doublet", "aileron_doublet", "dutch_roll")
LATERAL = ("dutch_roll", "aileron_roll")
#: Lateral-run method of the result and of the baseline.
LATERAL_METHOD, BASELINE_METHOD = "fem", "oe"


def flights(quick: bool) -> dict[str, str]:
    """Aircraft per sortie flown: both demo aircraft, ``--quick`` the light one."""
    return QUICK_FLIGHTS if quick else FLIGHTS


def fly(root: Path, quick: bool) -> dict[str, float]:
    """Write the aircraft files and the sorties (in parallel); seconds per flight."""
    from ftdb.sim import demo

    demo.write_aircraft(root)
    jobs = [j for j in demo.flight_jobs(root) if j.plan.name in flights(quick)]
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


def analyse(
    settings: Any, job: tuple[str, str, list[int], float, str]
) -> tuple[int | None, Any, float]:
    """One run in a worker process: (run id, its warnings, CPU s), or (None, the error, CPU s)."""
    from analysis.jobs.derivatives import run_derivatives
    from ftdb.catalog import Catalog

    _, model, ids, _, method = job
    cat = Catalog(settings)
    c0 = time.process_time()
    try:
        res = run_derivatives(cat, ids, model=model, method=method)
    except Exception as exc:  # noqa: BLE001 - reported, the benchmark goes on
        return None, str(exc), time.process_time() - c0
    finally:
        cat.close()
    return res.run_id, list(res.warnings), time.process_time() - c0


def flight_conditions(tables: Any) -> list[dict[str, float]]:
    """The distinct flight conditions (mean alpha [rad], Mach) of the derivative estimates."""
    import numpy as np

    from analysis.aero.fit import condition_groups

    pts = [p for p in tables.points if p["parameter"] not in ("CD0", "k")]
    x = np.array([[p[a] for a in tables.grid.axes] for p in pts])
    groups = condition_groups(tables.grid, x)
    return [{a: round(float(x[groups == g, d].mean()), 4) for d, a in enumerate(tables.grid.axes)}
            for g in np.unique(groups)]  # fmt: skip


def reject_constants(cat: Any, aircraft: str, lateral_runs: list[int]) -> list[int]:
    """Reject, as the reviewer, the Cl0 and Cn0 estimates of the accepted lateral runs; their
    ids. Filter error shares them over the maneuvers, where they absorb the control-position
    sensor biases (demo: da and dr 0.1 deg, Cl0 about Clda * 0.1 deg); output error fits them
    per maneuver (``moment_biases``), so they never reach its tables either."""
    from analysis.jobs.aero import accepted_estimates
    from analysis.jobs.derivatives_setup import MOMENT_BIASES
    from ftdb.reviews import add_review

    frame, _ = accepted_estimates(cat, aircraft, CONFIG)
    hit = frame[
        frame["run_id"].isin(lateral_runs) & frame["parameter"].isin(MOMENT_BIASES["lateral"])
    ]
    for rid, eid in zip(hit["run_id"], hit["estimate_id"], strict=True):
        add_review(cat, int(rid), "rejected", "constant term: absorbs control-sensor biases",
                   estimate_id=int(eid), user=REVIEWER)  # fmt: skip
    return [int(e) for e in hit["estimate_id"]]


def built_check(cat: Any, aircraft: str) -> dict[str, Any]:
    """Build the aircraft's clean database from the accepted runs and check it against truth."""
    from analysis.aero.accuracy import estimate_check, truth_check
    from analysis.jobs.aero import build_database, load_database
    from ftdb.sim.fleet import aero_truth

    summary = build_database(cat, aircraft, configuration=CONFIG)
    _, tables = load_database(cat, aircraft, configuration=CONFIG)

    def truth(**cond: float) -> dict[str, float]:
        return aero_truth(aircraft, CONFIG, **cond)

    return {
        "version": summary["version"], "runs_used": sorted(summary["runs"]),
        "conditions": flight_conditions(tables), "warnings": summary["warnings"],
        "check": truth_check(tables, truth),
        "estimates": estimate_check(tables.points, truth, tables.grid.axes),
        "diagnostics": tables.settings.get("diagnostics", {}),
    }  # fmt: skip


def run_all(root: Path, quick: bool) -> dict[str, Any]:
    """The whole path; returns what the figures need."""
    from ftdb.catalog import Catalog
    from ftdb.reviews import add_review
    from ftdb.settings import load_settings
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
    planned = {ac: plan_runs(cat, ac) for ac in flights(quick).values()}
    both = (LATERAL_METHOD, BASELINE_METHOD)
    jobs = [(ac, model, ids, mach, m) for ac, items in planned.items()
            for model, ids, mach in items
            for m in (both if model == "lateral" else ("oe",))]  # fmt: skip
    # the longest first (filter-error lateral runs, then output-error ones): no lone tail
    jobs.sort(key=lambda j: (j[1] != "lateral", j[4] != LATERAL_METHOD))
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        done = list(pool.map(analyse, [cat.settings] * len(jobs), jobs))
    pairs = list(zip(jobs, done, strict=True))
    out["lateral_cpu_s"] = {m: [c for (_, model, _, _, mm), (_, _, c) in pairs
                                if model == "lateral" and mm == m] for m in both}  # fmt: skip
    for aircraft in flights(quick).values():
        runs, failures = [], []
        for (ac, model, ids, mach, method), (run_id, outcome, cpu) in zip(jobs, done, strict=True):
            if ac != aircraft:
                continue
            if run_id is None:
                failures.append(f"{model} {method} {ids}: {outcome}")
                continue
            runs.append({"run": run_id, "model": model, "method": method, "maneuvers": ids,
                         "mach": mach, "cpu_s": round(cpu, 2), "warnings": outcome})  # fmt: skip
        out["aircraft"][aircraft] = {"runs": runs, "failures": failures}
        for variant, lateral in (("baseline", BASELINE_METHOD), ("result", LATERAL_METHOD)):
            for r in runs:
                if r["model"] == "lateral" and r["method"] != lateral and variant == "result":
                    add_review(cat, r["run"], "rejected", "aero benchmark: the other method",
                               user=REVIEWER)  # fmt: skip
                elif r["model"] != "lateral" and variant == "result":
                    continue  # accepted for the baseline already
                elif r["model"] != "lateral" or r["method"] == lateral:
                    add_review(cat, r["run"], "accepted", "aero benchmark", user=REVIEWER)
            if variant == "result":
                out["aircraft"][aircraft]["rejected_constants"] = reject_constants(
                    cat, aircraft, [r["run"] for r in runs if r["model"] == "lateral"]
                )
            out["aircraft"][aircraft][variant] = built_check(cat, aircraft)
    cat.close()
    out["timings"] = {"fly_s": t_fly - t0, "ingest_s": t_ingest - t_fly,
                      "analyse_build_s": time.perf_counter() - t_ingest,
                      "total_s": time.perf_counter() - t0, "cpu_s": cpu_seconds()}  # fmt: skip
    return out


def figures_for(res: dict[str, Any], quick: bool) -> list[dict[str, Any]]:
    """The done-when figures per aircraft and over all (baseline: the build with the
    output-error lateral runs; of the wall time: the run's CPU time)."""
    figs: list[dict[str, Any]] = []
    tot = {v: [0, 0, 0, 0] for v in ("baseline", "result")}  # flight, within, prior, equal
    for ac, d in res["aircraft"].items():
        short = ac.removeprefix("ftdb-")
        r, b = d["result"], d["baseline"]
        c, cb = r["check"], b["check"]
        worst = {n: round(v["max_abs_z"], 2) for n, v in c["coefficients"].items() if v["n"]}
        figs.append(figure(f"aero_{short}_conditions", float(len(r["conditions"])), "conditions",
                           float(len(b["conditions"])), ">= 3", len(r["conditions"]) >= 3,
                           conditions=r["conditions"]))  # fmt: skip
        figs.append(figure(f"aero_{short}_within_2se", c["fraction_within"], "fraction",
                           cb["fraction_within"],
                           "1.0 (every node with flight data within 2 table SE of truth)",
                           c["n_within"] == c["n_flight_nodes"] and c["n_flight_nodes"] > 0,
                           lateral_method=LATERAL_METHOD, baseline_method=BASELINE_METHOD,
                           nodes=c["n_flight_nodes"], rms_z=c["rms_z"], max_abs_z=worst,
                           baseline_max_abs_z={n: round(v["max_abs_z"], 2)
                                               for n, v in cb["coefficients"].items() if v["n"]},
                           misses=misses(c), estimates=r["estimates"],
                           baseline_estimates=b["estimates"], failures=d["failures"],
                           diagnostics=r["diagnostics"]))  # fmt: skip
        figs.append(figure(f"aero_{short}_prior_where_no_data", prior_fraction(c), "fraction",
                           prior_fraction(cb), "1.0 (equal to the prediction)",
                           c["n_prior_equal"] == c["n_prior_nodes"],
                           nodes=c["n_prior_nodes"]))  # fmt: skip
        for v, cc in (("baseline", cb), ("result", c)):
            t = tot[v]
            t[0], t[1] = t[0] + cc["n_flight_nodes"], t[1] + cc["n_within"]
            t[2], t[3] = t[2] + cc["n_prior_nodes"], t[3] + cc["n_prior_equal"]
    (n_f, n_w, _, _), (b_f, b_w, _, _) = tot["result"], tot["baseline"]
    figs.append(figure("aero_within_2se", n_w / n_f if n_f else 0.0, "fraction",
                       b_w / b_f if b_f else None, "1.0", n_w == n_f and n_f > 0, nodes=n_f,
                       lateral_method=LATERAL_METHOD, baseline_method=BASELINE_METHOD))  # fmt: skip
    cpu = res["lateral_cpu_s"]
    fem, oe = (sum(cpu[m]) / len(cpu[m]) if cpu[m] else float("nan")
               for m in (LATERAL_METHOD, BASELINE_METHOD))  # fmt: skip
    figs.append(figure("aero_lateral_run_cpu", fem, "s", oe, "measured, no target", True,
                       per_run={m: [round(x, 2) for x in v] for m, v in cpu.items()},
                       note=f"mean CPU per lateral run: {LATERAL_METHOD} (value) beside "
                            f"{BASELINE_METHOD} (baseline), same run"))  # fmt: skip
    limit = 60.0 if quick else 600.0
    tm = res["timings"]
    figs.append(figure("aero_wall" + ("_quick" if quick else ""), tm["total_s"], "s",
                       tm["cpu_s"], f"< {limit:g} s", tm["total_s"] < limit, timings=tm,
                       aircraft=sorted(res["aircraft"]), load_1min=res.get("load_1min"),
                       baseline_is="user + system CPU of the run, workers included (the wall "
                                   "at idle on 2 cores is about half of it)"))  # fmt: skip
    return figs


def prior_fraction(check: dict[str, Any]) -> float:
    """Fraction of the nodes without flight data equal to the prediction (1 if none)."""
    n = check["n_prior_nodes"]
    return check["n_prior_equal"] / n if n else 1.0


def misses(check: dict[str, Any]) -> dict[str, Any]:
    """Per coefficient with a node beyond 2 SE: nodes missed of nodes with data, largest |z|."""
    return {n: {"missed": v["n"] - v["within"], "of": v["n"],
                "max_abs_z": round(v["max_abs_z"], 2)}
            for n, v in check["coefficients"].items()
            if v["n"] and v["within"] < v["n"]}  # fmt: skip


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
    write_results("aero_quick" if args.quick else "aero", figures_for(res, args.quick),
                  quick=args.quick)  # fmt: skip


if __name__ == "__main__":
    main()
