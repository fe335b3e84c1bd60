"""The demo chain: simulate flights with known truth, build a catalog, ingest, analyse.

``run_demo`` is what ``ftdb demo`` runs; every step calls a public Python API:
``ftdb.sim.demo.generate`` (files + truth), ``Catalog.init`` and ``add_aircraft_file``,
``ingest.pipeline.ingest_paths`` (readers, profile, derived channels, checks, segmentation,
compatibility per maneuver),
the demo test matrix (``ftdb.testpoints``), and the analysis jobs when they are present.
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ftdb.catalog import Catalog

Say = Callable[[str], None]


@dataclass
class DemoSummary:
    """What the demo made: files, catalog contents, analysis runs, timings [s]."""

    data_dir: str
    aircraft: list[str] = field(default_factory=list)
    ingested: list[dict[str, Any]] = field(default_factory=list)
    maneuvers: int = 0
    runs: list[dict[str, Any]] = field(default_factory=list)
    coverage: dict[str, dict[str, int]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)


def _has(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def run_demo(
    catalog: Catalog,
    data_dir: str | Path,
    *,
    quick: bool = False,
    seed: int = 0,
    analyses: bool = True,
    say: Say = print,
) -> DemoSummary:
    """Generate demo data in ``data_dir``, load it into ``catalog`` and run the analyses."""
    from ftdb.sim import demo as sim_demo
    from ingest.pipeline import ingest_paths

    data_dir = Path(data_dir)
    summary = DemoSummary(data_dir=str(data_dir))
    t0 = time.perf_counter()
    say(f"simulating demo flights into {data_dir} ...")
    sim_demo.generate(data_dir, quick=quick, seed=seed)
    summary.timings["simulate_s"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    catalog.init()
    for f in sorted((data_dir / "aircraft").glob("*.toml")):
        catalog.add_aircraft_file(f, replace=True)
        summary.aircraft.append(f.stem)
    say(f"catalog ready: {len(summary.aircraft)} aircraft")
    # compatibility per maneuver at ingest: the analyses then use the corrected channels
    results = ingest_paths(catalog, [data_dir / "flights"], config={"compat": "on"})
    summary.ingested = [r.as_dict() for r in results]
    failed = [r for r in results if r.status == "failed"]
    if failed:
        raise RuntimeError(f"demo ingest failed: {failed[0].error}")
    summary.timings["ingest_s"] = time.perf_counter() - t1
    say(
        f"ingested {sum(r.status == 'ingested' for r in results)} file(s), "
        f"{sum(r.status == 'skipped' for r in results)} already there"
    )

    from ftdb.query import query_maneuvers

    summary.maneuvers = len(query_maneuvers(catalog, with_runs=False))
    from ftdb.testpoints import coverage, coverage_summary, import_matrix_file, match

    matrices = write_test_matrices(data_dir, quick=quick)
    for camp in _campaigns(matrices):
        import_matrix_file(catalog, camp["name"], camp["path"], aircraft=camp["aircraft"])
        match(catalog, camp["name"])
    if analyses:
        t2 = time.perf_counter()
        summary.runs = _analyses(catalog, quick=quick, say=say)
        summary.timings["analyses_s"] = time.perf_counter() - t2
    for camp in _campaigns(matrices):
        rows = coverage(catalog, camp["name"], configuration=False)
        summary.coverage[camp["name"]] = coverage_summary(rows)
    summary.timings["total_s"] = time.perf_counter() - t0
    return summary


# Demo maneuver kinds (ftdb.sim.maneuvers.DESIGNS) -> maneuver types of ftdb.vocab.
KIND_TYPE = {
    "short_period_3211": "short_period",
    "short_period_doublet": "short_period",
    "aileron_doublet": "aileron_roll",
}


def write_test_matrices(data_dir: Path, *, quick: bool = False) -> Path:
    """The demo's planned test matrices, one CSV per aircraft, from the demo flight plans:
    a test point per leg condition and maneuver type, plus one point nobody flew."""
    from ftdb.atmosphere import speed_of_sound, temperature
    from ftdb.sim.demo import plans

    folder = data_dir / "testpoints"
    folder.mkdir(parents=True, exist_ok=True)
    points: dict[str, dict[tuple, dict[str, Any]]] = {}
    for aircraft, plan, _turb in plans(quick):
        for leg in plan.legs:
            mach = round(float(leg.vtas / speed_of_sound(temperature(leg.altitude))), 3)
            for kind in leg.maneuvers:
                mtype = KIND_TYPE.get(kind, kind)
                key = (mtype, leg.altitude, mach, leg.config)
                points.setdefault(aircraft, {})[key] = {
                    "maneuver_type": mtype,
                    "altitude": leg.altitude,
                    "mach": mach,
                    "config.name": leg.config,
                }
    header = ["name", "maneuver_type", "altitude", "altitude_tol", "mach", "mach_tol",
              "config.name"]  # fmt: skip
    for aircraft, pts in points.items():
        rows = sorted(pts.values(), key=lambda r: (r["altitude"], r["mach"], r["maneuver_type"]))
        first = rows[0]
        rows.append({**first, "altitude": first["altitude"] + 3000.0})  # planned, not flown
        lines = [",".join(header)]
        for i, r in enumerate(rows, start=1):
            lines.append(
                f"TP-{i:02d},{r['maneuver_type']},{r['altitude']:.0f},150,{r['mach']},0.02,"
                f"{r['config.name']}"
            )
        (folder / f"{aircraft}.testmatrix.csv").write_text("\n".join(lines) + "\n")
    return folder


def _campaigns(folder: Path) -> list[dict[str, Any]]:
    """One campaign per aircraft matrix ``<aircraft>.testmatrix.csv``."""
    return [
        {"name": f"demo-{f.name.split('.')[0]}", "path": f, "aircraft": f.name.split(".")[0]}
        for f in sorted(folder.glob("*.testmatrix.csv"))
    ]


def _analyses(catalog: Catalog, *, quick: bool, say: Say) -> list[dict[str, Any]]:
    """Run the analysis jobs on the demo maneuvers; each writes its runs back."""
    import importlib

    runs: list[dict[str, Any]] = []
    for module, what in (
        ("analysis.jobs.derivatives", "derivative estimation"),
        ("analysis.jobs.polar", "drag polars"),
    ):
        if not _has(module):
            continue
        job = importlib.import_module(module)
        if not hasattr(job, "demo_runs"):
            continue
        new = job.demo_runs(catalog, quick=quick)
        runs += new
        n_done, n_warn = (sum(r.get("status") == k for r in new) for k in ("done", "warn"))
        say(f"{what}: {len(new)} run(s), {n_done} done, {n_warn} warn (fit diagnostics)")
    return runs
