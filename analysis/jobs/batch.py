"""Batch job: one derivatives run per maneuver of a query, in parallel worker processes.

``run_batch(catalog, "type=short_period aircraft=NAME", model="short_period", method="oe",
workers=2)`` resolves the maneuvers once in the calling process and hands them out in chunks
to ``workers`` processes (``multiprocessing``, one pipe each; ``fork`` where the platform has
it, as it starts a worker without re-importing numpy, scipy and the package, else ``spawn``).
Each worker opens its own catalog connection from the catalog's settings (a forked worker
never touches the parent's connections), limits BLAS and OpenMP to one thread (in the
environment, read when a spawned worker imports numpy) and runs
``analysis.jobs.derivatives.run_derivatives`` on one maneuver at a time: every run is written
back by the worker as soon as it finishes (SQLite in WAL mode with a busy timeout,
``ftdb.db.make_engine``; PostgreSQL as it is). A maneuver that fails is recorded as a failed
run with its error (also when it fails before estimation starts, e.g. a missing channel) and
the batch goes on. A worker tells the parent as each maneuver starts and ends; one that dies
(killed, crashed) fails the maneuver it was running (its run marked failed with the cause,
e.g. ``worker process 123 died (signal 9, SIGKILL) while running maneuver 7``), and the
maneuvers it had not started go to the other workers and to a new worker in its place; the
runs that finished are kept, none is left 'running'. Every run carries the batch's id in its
parameters (``batch``). The parent only receives a small summary per maneuver (no arrays), so
it is not a serialisation bottleneck. ``workers=1`` runs in the calling process (no pool).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import statistics
import time
import uuid
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import asdict, dataclass, field
from multiprocessing import connection as mp_connection
from multiprocessing.connection import Connection
from typing import Any

from ftdb.catalog import Catalog
from ftdb.permissions import check as check_permission

__all__ = ["BatchItem", "BatchResult", "WorkerDiedError", "run_batch"]

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")  # fmt: skip
JOB_OPTIONS = ("model", "method", "bias_free", "absent", "fixed", "use_compatibility",
               "category", "outputs", "store_series", "f_in", "f_out",
               "moment_biases", "accel_position", "start", "x0", "max_iter", "tol", "gain",
               "interpolation", "noise", "force")  # fmt: skip


@dataclass(frozen=True)
class BatchItem:
    """The outcome of one maneuver: status done or failed, its run (failed runs too), the
    error text, the estimates and standard errors, the job's wall and CPU time [s] and the
    process id (``worker``) that ran it (times 0 when that worker died inside it)."""

    maneuver_id: int
    status: str
    run_id: int | None
    error: str | None = None
    estimates: dict[str, float] | None = None
    std_errors: dict[str, float] | None = None
    wall_s: float = 0.0
    cpu_s: float = 0.0
    worker: int = 0
    process_cpu_s: float = 0.0  # CPU time of the process that ran it, when it finished
    warnings: tuple[str, ...] = ()  # a done run's fit diagnostics that warn (run status warn)


@dataclass(frozen=True)
class BatchResult:
    """Every maneuver's outcome (in the order of the query) and the batch's figures."""

    items: tuple[BatchItem, ...]
    model: str
    method: str
    workers: int
    wall_s: float

    @property
    def n_done(self) -> int:
        return sum(i.status == "done" for i in self.items)

    @property
    def n_warn(self) -> int:
        """Done runs whose fit diagnostics warn (their run status is 'warn')."""
        return sum(i.status == "done" and bool(i.warnings) for i in self.items)

    @property
    def n_failed(self) -> int:
        return sum(i.status == "failed" for i in self.items)

    @property
    def throughput(self) -> float:
        """Maneuvers per second of wall time."""
        return len(self.items) / self.wall_s if self.wall_s > 0 else math.inf

    def estimate_summary(self) -> list[dict[str, Any]]:
        """Per parameter over the done runs: count, median, min, max."""
        values: dict[str, list[float]] = {}
        for it in self.items:
            for k, v in (it.estimates or {}).items():
                values.setdefault(k, []).append(v)
        return [
            {"parameter": k, "n": len(v), "median": statistics.median(v), "min": min(v),
             "max": max(v)}
            for k, v in values.items()
        ]  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view."""
        return {
            "model": self.model,
            "method": self.method,
            "workers": self.workers,
            "wall_s": self.wall_s,
            "n": len(self.items),
            "done": self.n_done,
            "warn": self.n_warn,
            "failed": self.n_failed,
            "throughput_per_s": self.throughput,
            "items": [asdict(i) for i in self.items],
            "estimates": self.estimate_summary(),
        }


class WorkerDiedError(RuntimeError):
    """A batch worker process ended while it ran a maneuver (killed, crashed, exited)."""


def _record_failure(catalog: Catalog, maneuver_id: int, kw: Mapping[str, Any], exc: Exception):
    """Store a failed run for a maneuver that failed before its run started."""
    from ftdb.catalog import CatalogError
    from ftdb.runs import RunRecorder, maneuver_data

    try:
        inputs = [maneuver_data(catalog, maneuver_id)]
    except (CatalogError, OSError, ValueError):
        inputs = []  # e.g. no such maneuver, or its store file is unreadable
    params = {"maneuvers": [maneuver_id], "corrected": kw["use_compatibility"]}
    params.update({k: kw[k] for k in ("bias_free", "absent", "fixed", "outputs") if kw.get(k)})
    params.update(kw.get("tags") or {})
    run = RunRecorder(
        catalog, kind="derivatives", method=kw["method"], model=kw["model"], parameters=params,
        inputs=inputs,
    )  # fmt: skip
    try:
        with run:
            raise exc
    except Exception:  # noqa: BLE001 - the error is stored on the run
        pass
    return run.run_id


def _one(catalog: Catalog, maneuver_id: int, kw: Mapping[str, Any], worker: int) -> BatchItem:
    """One maneuver's run; any error ends as a failed run, never as an exception."""
    from analysis.jobs.derivatives import run_derivatives

    t0, c0 = time.perf_counter(), time.process_time()
    try:
        res = run_derivatives(catalog, [maneuver_id], **kw)
    except Exception as exc:  # noqa: BLE001 - a bad maneuver must not stop the batch
        run_id = getattr(exc, "ftdb_run_id", None)
        if run_id is None:
            run_id = _record_failure(catalog, maneuver_id, kw, exc)
        return BatchItem(
            maneuver_id, "failed", run_id, f"{type(exc).__name__}: {exc}",
            wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0, worker=worker,
            process_cpu_s=time.process_time(),
        )  # fmt: skip
    return BatchItem(
        maneuver_id, "done", res.run_id, None, dict(res.estimates), dict(res.std_errors),
        time.perf_counter() - t0, time.process_time() - c0, worker, time.process_time(),
        warnings=tuple(res.warnings),
    )  # fmt: skip


def _lost(catalog: Catalog, maneuver_id: int, kw: Mapping[str, Any], message: str, worker: int):
    """The outcome of a maneuver whose worker ended while running it, from the catalog: the
    batch's run of it as the worker left it (done or failed: kept; still 'running': marked
    failed with ``message``), or a new failed run when the worker had not started one."""
    from sqlalchemy import select

    from ftdb.models import AnalysisRun, RunInput
    from ftdb.models.base import utcnow

    error = f"{WorkerDiedError.__name__}: {message}"
    batch_id = kw["tags"]["batch"]
    with catalog.session() as s:
        q = (select(AnalysisRun).join(RunInput).where(RunInput.maneuver_id == maneuver_id)
             .where(AnalysisRun.kind == "derivatives").order_by(AnalysisRun.id.desc()))  # fmt: skip
        run = next((r for r in s.scalars(q) if (r.parameters or {}).get("batch") == batch_id),
                   None)  # fmt: skip
        if run is not None and run.status in ("done", "warn"):  # finished
            est = {e.parameter: e.value for e in run.estimates}
            sd = {e.parameter: e.std_error for e in run.estimates if e.std_error is not None}
            warns = tuple((run.result or {}).get("warnings") or ())
            return BatchItem(maneuver_id, "done", run.id, None, est, sd, worker=worker,
                             warnings=warns)  # fmt: skip
        if run is not None and run.status == "failed":
            return BatchItem(maneuver_id, "failed", run.id, run.error, worker=worker)
        if run is not None:  # 'running': the worker ended inside the run
            run.status, run.error, run.finished_at = "failed", error, utcnow()
            run_id = run.id
    if run is None:
        run_id = _record_failure(catalog, maneuver_id, kw, WorkerDiedError(message))
    return BatchItem(maneuver_id, "failed", run_id, error, worker=worker)


def _exit_cause(code: int | None) -> str:
    """``exit code 3`` or ``signal 9, SIGKILL`` from a process's exit code."""
    if code is None:
        return "still running"
    if code >= 0:
        return f"exit code {code}"
    try:
        return f"signal {-code}, {signal.Signals(-code).name}"
    except ValueError:
        return f"signal {-code}"


# -- worker processes ---------------------------------------------------------------------
def _worker(
    conn: Connection,
    settings: Any,
    plugins: Sequence[str],
    kw: dict[str, Any],
    inherited: Sequence[int] = (),
) -> None:
    """Worker process: its own catalog connection, user-model modules imported; runs the
    chunks the parent sends, telling it as each maneuver starts and ends. ``Connection.send``
    writes through to the pipe, so what was sent survives the process being killed.
    ``inherited``: the parent's pipe ends a forked worker holds copies of (closed, so that
    it sees the pipe end when the parent goes)."""
    from analysis.jobs.derivatives import import_plugins

    for fd in inherited:
        with suppress(OSError):
            os.close(fd)
    try:
        import_plugins(plugins)
        catalog = Catalog(settings)
    except Exception as exc:  # noqa: BLE001 - told to the parent, which fails the maneuvers
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    pid = os.getpid()
    conn.send(("ready", None))
    while (chunk := conn.recv()) is not None:
        for mid in chunk:
            conn.send(("start", mid))
            conn.send(("item", _one(catalog, mid, kw, pid)))
        conn.send(("ready", None))
    catalog.close()


@dataclass
class _Worker:
    """The parent's view of one worker: its process, pipe, the maneuvers sent to it and not
    yet reported, the one it is running, and whether it was told to stop."""

    process: Any
    conn: Connection
    pending: list[int] = field(default_factory=list)
    current: int | None = None
    stopping: bool = False
    error: str | None = None


def _run_workers(
    catalog: Catalog,
    ids: Sequence[int],
    kw: dict[str, Any],
    *,
    workers: int,
    size: int,
    plugins: Sequence[str],
    start_method: str,
    arrived: Callable[[BatchItem], None],
) -> None:
    """Hand the chunks of ``ids`` to ``workers`` processes and pass every maneuver's outcome
    to ``arrived``. A worker that ends while running a maneuver fails that maneuver (its run
    marked failed with the cause, e.g. ``signal 9``); the maneuvers it had not started go to
    the other workers and a new worker takes its place. Workers that end before running any
    maneuver (e.g. at start) ``workers`` times over fail the maneuvers still waiting."""
    ctx = multiprocessing.get_context(start_method)
    queue = deque(_chunks(ids, size))
    live: dict[Connection, _Worker] = {}
    n_workers = min(workers, len(queue))
    idle_deaths = 0

    def start() -> None:
        parent, child = ctx.Pipe()
        forked = (*[c.fileno() for c in live], parent.fileno()) if start_method == "fork" else ()
        p = ctx.Process(target=_worker, args=(child, catalog.settings, tuple(plugins), kw, forked),
                        daemon=True)  # fmt: skip
        with _one_thread_env():
            p.start()
        child.close()  # the parent's copy: EOF on ``parent`` once the worker has gone
        live[parent] = _Worker(p, parent)

    def ended(w: _Worker) -> None:
        nonlocal idle_deaths
        w.process.join(timeout=30)
        if w.stopping and not w.pending and w.process.exitcode == 0:
            return
        pid, cause = w.process.pid, _exit_cause(w.process.exitcode)
        if w.current is not None:
            mid = w.current
            w.pending.remove(mid)
            msg = f"worker process {pid} died ({cause}) while running maneuver {mid}"
            arrived(_lost(catalog, mid, kw, msg, pid))
        else:
            idle_deaths += 1
        if w.pending:
            queue.appendleft(list(w.pending))
        if idle_deaths >= n_workers:
            why = w.error or f"worker process {pid} ended ({cause})"
            for mid in [m for chunk in queue for m in chunk]:
                msg = f"maneuver {mid} not run: worker processes keep ending: {why}"
                arrived(_lost(catalog, mid, kw, msg, pid))
            queue.clear()
        elif queue and len(live) < n_workers:
            start()

    for _ in range(n_workers):
        start()
    try:
        while live:
            for conn in mp_connection.wait(list(live)):
                w = live[conn]
                try:
                    kind, value = conn.recv()
                except (EOFError, OSError):
                    del live[conn]
                    conn.close()
                    ended(w)
                    continue
                if kind == "start":
                    w.current = value
                elif kind == "item":
                    w.current = None
                    w.pending.remove(value.maneuver_id)
                    arrived(value)
                elif kind == "ready":
                    w.pending = queue.popleft() if queue else []
                    w.stopping = not w.pending
                    conn.send(w.pending or None)
                else:  # "error": the worker could not start; it ends next
                    w.error = value
    finally:
        for w in live.values():  # only when this process is interrupted
            w.process.terminate()
            w.process.join(timeout=30)
            if w.current is not None:
                msg = f"batch stopped while worker process {w.process.pid} ran maneuver {w.current}"
                arrived(_lost(catalog, w.current, kw, msg, w.process.pid))


@contextmanager
def _one_thread_env():
    """BLAS/OpenMP to one thread in processes started inside the block."""
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    os.environ.update({k: "1" for k in THREAD_VARS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _chunks(ids: Sequence[int], size: int) -> list[list[int]]:
    return [list(ids[i : i + size]) for i in range(0, len(ids), size)]


def run_batch(
    catalog: Catalog,
    maneuvers: str | Sequence[int],
    *,
    model: str = "short_period",
    method: str = "oe",
    workers: int = 1,
    chunksize: int | None = None,
    plugins: Sequence[str] = (),
    start_method: str | None = None,
    progress: Callable[[int, int, BatchItem], None] | None = None,
    **job: Any,
) -> BatchResult:
    """One ``run_derivatives`` run per maneuver of ``maneuvers`` (ids or a query string).

    ``workers`` processes (1: in this process) take chunks of ``chunksize`` maneuvers
    (default: at least eight chunks per worker, at most 4 maneuvers each, so that the workers
    finish together); ``start_method`` fork, spawn or forkserver (default fork where
    available, else spawn); ``plugins`` are modules the
    workers import first (e.g. ones registering user models); ``job`` keywords go to
    ``run_derivatives`` (``bias_free``, ``absent``, ``fixed``, ``use_compatibility``,
    ``outputs``, ...). ``progress(done, total, item)`` is called in this process as each
    maneuver's result arrives. Returns the outcomes in query order: every maneuver done or
    failed, also when a worker process dies (that maneuver failed with the cause, the
    others run by the remaining workers). Every run carries the batch's id in its
    parameters (``batch``).
    """
    from analysis.estimation import EstimationError
    from analysis.jobs.derivatives import check_request, import_plugins
    from analysis.jobs.derivatives_controls import check_controls
    from analysis.jobs.derivatives_plan import CONTROL_KEYS
    from analysis.jobs.lookup import resolve_maneuvers

    bad = sorted(set(job) - set(JOB_OPTIONS))
    if bad:
        raise EstimationError(f"run_batch: unknown option(s) {', '.join(bad)}")
    check_request(method=method)
    check_controls(method, {k: job.get(k) for k in CONTROL_KEYS})
    if workers < 1:
        raise EstimationError("run_batch: workers must be at least 1")
    import_plugins(plugins)
    check_request(model=model)
    check_permission(catalog, "analyse")  # a viewer is refused before any worker starts
    kw: dict[str, Any] = {"model": model, "method": method, "use_compatibility": True, **job,
                          "tags": {"batch": uuid.uuid4().hex}}  # fmt: skip
    ids = list(dict.fromkeys(resolve_maneuvers(catalog, maneuvers)))
    t0 = time.perf_counter()
    results: dict[int, BatchItem] = {}

    def arrived(item: BatchItem) -> None:
        results[item.maneuver_id] = item
        if progress is not None:
            progress(len(results), len(ids), item)

    if workers == 1:
        for mid in ids:
            arrived(_one(catalog, mid, kw, os.getpid()))
    else:
        size = chunksize or max(1, min(4, len(ids) // (8 * workers)))
        if start_method is None:
            methods = multiprocessing.get_all_start_methods()
            start_method = "fork" if "fork" in methods else "spawn"
        _run_workers(catalog, ids, kw, workers=workers, size=size, plugins=plugins,
                     start_method=start_method, arrived=arrived)  # fmt: skip
    return BatchResult(
        items=tuple(results[i] for i in ids), model=model, method=method, workers=workers,
        wall_s=time.perf_counter() - t0,
    )  # fmt: skip
