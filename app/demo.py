"""The demo chain: simulate flights with known truth, build a catalog, ingest, analyse.

``run_demo`` is what ``ftdb demo`` runs; every step calls a public Python API:
``ftdb.sim.demo.write_flight`` (files + truth), ``Catalog.init`` and ``add_aircraft_file``,
``ingest.pipeline.ingest_paths`` (readers, profile, derived channels, checks, segmentation),
``ingest.compatibility.step.run_on_record`` (compatibility per maneuver), the demo test
matrix (``ftdb.testpoints``), and each analysis job's ``demo_plan``/``demo_run``.

The heavy steps run in parallel on a local Dask cluster (``app.demo_tasks``): the sorties
(largest first), the compatibility checks of each record as soon as it is ingested, and each
analysis run as soon as the checks of its maneuvers are stored. Ingest itself (short: read,
derive, segment) stays in the calling process, one file at a time in file-name order, so
record and maneuver ids do not depend on which sortie finished first. One progress line per step.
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

# the analysis jobs the demo runs: module, what the summary line calls it
DEMO_JOBS = (("analysis.jobs.derivatives", "derivative estimation"),
             ("analysis.jobs.polar", "drag polars"))  # fmt: skip
# task priorities (higher first): sorties, then checks, then analyses by expected cost
_PRIORITY_FLY, _PRIORITY_COMPAT = 100, 50
_COST = {("derivatives", "fem"): 40, ("derivatives", "oe"): 30, ("polar", "model"): 20}
# maneuvers per compatibility task; a turbulent one (filter error) counts as four
_COMPAT_CHUNK = 4


@dataclass
class DemoSummary:
    """What the demo made: files, catalog contents, analysis runs, timings [s].

    ``timings``: wall-clock span of each step (they overlap) and ``total_s``; ``task_s``: the
    time the tasks of each step took, summed over workers (about their CPU time)."""

    data_dir: str
    aircraft: list[str] = field(default_factory=list)
    ingested: list[dict[str, Any]] = field(default_factory=list)
    maneuvers: int = 0
    runs: list[dict[str, Any]] = field(default_factory=list)
    coverage: dict[str, dict[str, int]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    task_s: dict[str, float] = field(default_factory=dict)
    workers: int = 1


def _has(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


class _Clock:
    """Elapsed seconds since the demo started, and the span of each step."""

    def __init__(self, say: Say) -> None:
        self.t0 = time.perf_counter()
        self.say = say
        self.spans: dict[str, list[float]] = {}

    def now(self) -> float:
        return time.perf_counter() - self.t0

    def mark(self, step: str, t_start: float | None = None) -> None:
        """Extend ``step``'s span to now (starting at ``t_start``, default now)."""
        t = self.now()
        span = self.spans.setdefault(step, [t if t_start is None else t_start, t])
        span[1] = t

    def line(self, msg: str) -> None:
        self.say(f"[{self.now():6.1f} s] {msg}")


def run_demo(
    catalog: Catalog,
    data_dir: str | Path,
    *,
    quick: bool = False,
    seed: int = 0,
    analyses: bool = True,
    say: Say = print,
    workers: int | None = None,
) -> DemoSummary:
    """Generate demo data in ``data_dir``, load it into ``catalog`` and run the analyses.

    ``workers``: processes for the parallel steps (default: the machine's cores, at most 4;
    1 runs them in a thread of this process). ``say`` gets one line per step."""
    from concurrent.futures import ThreadPoolExecutor

    from app.demo_tasks import close_client, default_workers, open_client
    from ftdb.sim import demo as sim_demo

    n_workers = default_workers() if workers is None else int(workers)
    data_dir = Path(data_dir)
    summary = DemoSummary(data_dir=str(data_dir), workers=n_workers)
    clock = _Clock(say)
    clock.line(f"simulating demo flights into {data_dir} on {n_workers} worker(s) ...")
    sim_demo.write_aircraft(data_dir)
    with ThreadPoolExecutor(max_workers=1) as starter:
        # the cluster starts (worker processes import their libraries) while the catalog is set up
        starting = starter.submit(open_client, catalog, n_workers)
        try:
            catalog.init()
            for f in sorted((data_dir / "aircraft").glob("*.toml")):
                catalog.add_aircraft_file(f, replace=True)
                summary.aircraft.append(f.stem)
        except BaseException:
            close_client(starting.result(), catalog)
            raise
        client = starting.result()
    clock.line(f"catalog ready: {len(summary.aircraft)} aircraft; {n_workers} worker(s) up")
    try:
        _pipeline(_Run(client, catalog, data_dir, summary, clock, quick, seed), analyses=analyses)
    finally:
        close_client(client, catalog)
    summary.timings.update({f"{k}_s": b - a for k, (a, b) in clock.spans.items()})
    summary.timings["total_s"] = clock.now()
    return summary


@dataclass
class _Run:
    """One demo being built: the Dask client, catalog, folder, summary, clock and options."""

    client: Any
    catalog: Catalog
    data_dir: Path
    summary: DemoSummary
    clock: _Clock
    quick: bool
    seed: int


def _pipeline(run: _Run, *, analyses: bool) -> None:
    """Fly, ingest, check, match test points and analyse (see the module docstring)."""
    from distributed import as_completed

    from app import demo_tasks

    client, catalog, data_dir, summary, clock, quick = (
        run.client, run.catalog, run.data_dir, run.summary, run.clock, run.quick,
    )  # fmt: skip
    settings = catalog.settings
    task_s = dict.fromkeys(("simulate", "write", "ingest", "compatibility", "analyses"), 0.0)
    summary.task_s = task_s
    compat_tasks = _fly_and_ingest(run)
    from ftdb.query import query_maneuvers

    summary.maneuvers = len(query_maneuvers(catalog, with_runs=False))
    from ftdb.testpoints import coverage, coverage_summary, import_matrix_file, match

    matrices = write_test_matrices(data_dir, quick=quick)
    for camp in _campaigns(matrices):
        import_matrix_file(catalog, camp["name"], camp["path"], aircraft=camp["aircraft"])
        match(catalog, camp["name"])
    planned = _plan_analyses(catalog, quick=quick) if analyses else []
    record_of = _maneuver_records(catalog)
    runs: list[Any] = []
    for module, item in planned:
        after = [f for r in sorted({record_of[m] for m in item["maneuvers"]})
                 for f in compat_tasks.get(r, ())]  # fmt: skip
        prio = _COST.get((item["kind"], item["method"]), 10)
        runs.append(client.submit(demo_tasks.analyse, settings, module, item, *after,
                                  priority=prio, pure=False))  # fmt: skip
    checks = [f for fs in compat_tasks.values() for f in fs]
    check_keys = {f.key for f in checks}
    n_checks = n_runs = 0
    for fut in as_completed([*checks, *runs], loop=client.loop):
        out = fut.result()
        if fut.key in check_keys:
            n_checks += 1
            clock.mark("compatibility", 0.0)
            task_s["compatibility"] += out["elapsed_s"]
            verdicts = ", ".join(f"{k} {v}" for k, v in out["verdicts"].items())
            what = "joint fit of " if out.get("joint") else ""
            clock.line(f"compatibility {n_checks}/{len(checks)}: record {out['record_id']}, "
                       f"{what}{len(out['maneuvers'])} maneuver(s) ({verdicts}) in "
                       f"{out['elapsed_s']:.1f} s")  # fmt: skip
        else:
            n_runs += 1
            clock.mark("analyses", 0.0)
            task_s["analyses"] += out["elapsed_s"]
            what = out.get("model") or "polar"
            clock.line(f"analyses {n_runs}/{len(runs)}: {out['kind']} {what} {out['method']} "
                       f"{out['aircraft']} {out['configuration']}: {out['status']} in "
                       f"{out['elapsed_s']:.1f} s")  # fmt: skip
    summary.runs = [f.result() for f in runs]  # plan order
    for module, what in DEMO_JOBS:
        new = [r for (m, _), r in zip(planned, summary.runs, strict=True) if m == module]
        if new:
            n_done, n_warn = (sum(r.get("status") == k for r in new) for k in ("done", "warn"))
            clock.line(f"{what}: {len(new)} run(s), {n_done} done, {n_warn} warn "
                       "(fit diagnostics)")  # fmt: skip
    for camp in _campaigns(matrices):
        rows = coverage(catalog, camp["name"], configuration=False)
        summary.coverage[camp["name"]] = coverage_summary(rows)


def _fly_and_ingest(run: _Run) -> dict[int, list[Any]]:
    """Fly the sorties on the workers (largest first), ingest each file here as it is written
    and submit its compatibility checks; returns record id -> its check tasks."""
    from app import demo_tasks
    from ftdb.sim import demo as sim_demo
    from ingest.pipeline import ingest_paths

    client, catalog, data_dir, summary, clock = (
        run.client, run.catalog, run.data_dir, run.summary, run.clock,
    )  # fmt: skip
    settings, task_s = catalog.settings, summary.task_s
    jobs = sim_demo.flight_jobs(data_dir, quick=run.quick, seed=run.seed)
    flights = {}
    for rank, i in enumerate(sorted(range(len(jobs)), key=lambda i: jobs[i].cost, reverse=True)):
        flights[i] = client.submit(demo_tasks.fly, jobs[i], priority=_PRIORITY_FLY - rank,
                                   pure=False, key=f"fly-{jobs[i].plan.name}")  # fmt: skip
    compat_tasks: dict[int, list[Any]] = {}  # record id -> its check tasks
    # ingest in file-name order (as a folder is ingested): the same ids on every run
    for n, i in enumerate(sorted(range(len(jobs)), key=lambda i: jobs[i].plan.name), start=1):
        flight = flights[i].result()
        clock.mark("simulate", 0.0)
        task_s["simulate"] += flight.simulate_s
        task_s["write"] += flight.write_s
        clock.line(f"simulate {n}/{len(jobs)}: {flight.name} ({flight.duration:.0f} s flown, "
                   f"{flight.n_maneuvers} maneuvers) in {flight.simulate_s:.1f} s; "
                   f"files written in {flight.write_s:.1f} s")  # fmt: skip
        t_in = clock.now()
        (res,) = ingest_paths(catalog, [data_dir / flight.csv], config={"compat": "off"})
        clock.mark("ingest", t_in)
        task_s["ingest"] += res.elapsed_s
        summary.ingested.append(res.as_dict())
        if res.status == "failed":
            raise RuntimeError(f"demo ingest failed: {res.error}")
        mans = _record_maneuvers(catalog, res.record_id)
        clock.line(f"ingest {n}/{len(jobs)}: {Path(res.path).name} {res.status} in "
                   f"{res.elapsed_s:.1f} s, segmented: {len(mans)} maneuvers")  # fmt: skip
        if res.status == "ingested":  # a record ingested before keeps its checks
            compat_tasks[res.record_id] = [
                client.submit(
                    demo_tasks.compat,
                    settings,
                    res.record_id,
                    chunk,
                    priority=_PRIORITY_COMPAT,
                    pure=False,
                )  # fmt: skip
                for chunk in _chunks(mans)
            ]
            # one set of sensor errors per record (the analyses apply the joint corrections)
            compat_tasks[res.record_id].append(client.submit(
                demo_tasks.compat_joint, settings, res.record_id,
                priority=_PRIORITY_COMPAT, pure=False,
            ))  # fmt: skip
    n_new = sum(r["status"] == "ingested" for r in summary.ingested)
    clock.line(f"ingested {n_new} file(s), {len(summary.ingested) - n_new} already there")
    return compat_tasks


def _record_maneuvers(catalog: Catalog, record_id: int | None) -> list[tuple[int, bool]]:
    """(id, turbulence flagged) of a record's maneuvers, in time order."""
    from sqlalchemy import select

    from ftdb.models import Maneuver

    if record_id is None:
        return []
    with catalog.session() as s:
        rows = s.execute(
            select(Maneuver.id, Maneuver.quality_flags)
            .where(Maneuver.record_id == record_id)
            .order_by(Maneuver.t_start, Maneuver.id)
        ).all()
    return [(int(i), "turbulence" in list(flags or ())) for i, flags in rows]


def _chunks(mans: list[tuple[int, bool]]) -> list[list[int]]:
    """Maneuver ids in consecutive chunks of about ``_COMPAT_CHUNK`` maneuvers' work (a
    turbulent maneuver's filter-error check costs about four)."""
    out: list[list[int]] = []
    cur: list[int] = []
    cost = 0
    for mid, rough in mans:
        cur.append(mid)
        cost += 4 if rough else 1
        if cost >= _COMPAT_CHUNK:
            out.append(cur)
            cur, cost = [], 0
    if cur:
        out.append(cur)
    return out


def _maneuver_records(catalog: Catalog) -> dict[int, int]:
    """maneuver id -> record id of every maneuver."""
    from sqlalchemy import select

    from ftdb.models import Maneuver

    with catalog.session() as s:
        return {int(m): int(r) for m, r in s.execute(select(Maneuver.id, Maneuver.record_id))}


def _plan_analyses(catalog: Catalog, *, quick: bool) -> list[tuple[str, dict[str, Any]]]:
    """(job module, run) of every demo run the analysis jobs plan."""
    import importlib

    out: list[tuple[str, dict[str, Any]]] = []
    for module, _what in DEMO_JOBS:
        if not _has(module):
            continue
        job = importlib.import_module(module)
        if hasattr(job, "demo_plan"):
            out += [(module, item) for item in job.demo_plan(catalog, quick=quick)]
    return out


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
