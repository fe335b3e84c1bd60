"""Batch job: one derivatives run per maneuver of a query, as tasks on Dask distributed.

``run_batch(catalog, "type=short_period aircraft=NAME", model="short_period", method="oe",
workers=2)`` resolves the maneuvers once in the calling process and submits one task per
maneuver to a Dask cluster (``ftdb.parallel``: a local cluster of ``workers`` processes with
one thread each, or the scheduler given by ``scheduler=`` / ``FTDB_SCHEDULER``). Each worker
opens its own catalog from the calling catalog's settings (once per process) and runs
``analysis.jobs.derivatives.run_derivatives`` on its maneuver: every run is written back by
the worker as soon as it finishes (SQLite in WAL mode with a busy timeout,
``ftdb.db.make_engine``; PostgreSQL as it is). A maneuver that fails is recorded as a failed
run with its error (also when it fails before estimation starts, e.g. a missing channel) and
the batch goes on. A worker that dies (killed, crashed) loses only the task it was running:
Dask runs it once more on another worker, which marks the dead attempt's run failed first;
if that worker dies too, the maneuver is failed with the cause (``worker process 123 died
while running maneuver 7 (...)``). Runs that finished are kept, none is left 'running'.
Every run carries the batch's id in its parameters (``batch``). The calling process receives
a small summary per maneuver (no arrays). ``workers=1`` without a scheduler runs in the
calling process.
"""

from __future__ import annotations

import math
import os
import statistics
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from ftdb.catalog import Catalog
from ftdb.permissions import check as check_permission

__all__ = ["BatchItem", "BatchResult", "WorkerDiedError", "run_batch"]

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


def _lost(catalog: Catalog, maneuver_id: int, kw: Mapping[str, Any], cause: str) -> BatchItem:
    """The outcome of a maneuver whose task was lost (its worker died, the batch stopped),
    from the catalog: the batch's run of it as the worker left it (done or failed: kept;
    still 'running': marked failed with the cause), or a new failed run when none started."""
    from ftdb.models.base import utcnow

    with catalog.session() as s:
        run = _batch_run(s, maneuver_id, kw["tags"]["batch"])
        if run is not None and run.status in ("done", "warn", "failed"):
            return _item_of(run, maneuver_id, getattr(run, "pid", None) or 0)
        message = _died_message(run, maneuver_id, cause)
        error = f"{WorkerDiedError.__name__}: {message}"
        if run is not None:  # 'running': the worker ended inside the run
            run.status, run.error, run.finished_at = "failed", error, utcnow()
            return BatchItem(maneuver_id, "failed", run.id, error, worker=run.pid or 0)
    run_id = _record_failure(catalog, maneuver_id, kw, WorkerDiedError(message))
    return BatchItem(maneuver_id, "failed", run_id, error)


def _task(settings: Any, maneuver_id: int, kw: dict[str, Any], plugins: Sequence[str]):
    """One maneuver on a Dask worker: the worker's catalog, the user's model modules, then
    the run. Run again after a worker died inside it, it keeps a finished run of this batch
    (no second run) and marks a run left 'running' failed before it starts a new one."""
    from analysis.jobs.derivatives import import_plugins
    from ftdb.parallel import worker_catalog

    import_plugins(plugins)
    catalog = worker_catalog(settings)
    earlier = _earlier_attempt(catalog, maneuver_id, kw)
    if earlier is not None:
        return earlier
    return _one(catalog, maneuver_id, kw, os.getpid())


def _batch_run(session: Any, maneuver_id: int, batch_id: str) -> Any:
    """The newest run of this batch that used the maneuver, or None."""
    from sqlalchemy import select

    from ftdb.models import AnalysisRun, RunInput

    q = (select(AnalysisRun).join(RunInput).where(RunInput.maneuver_id == maneuver_id)
         .where(AnalysisRun.kind == "derivatives").order_by(AnalysisRun.id.desc()))  # fmt: skip
    return next(
        (r for r in session.scalars(q) if (r.parameters or {}).get("batch") == batch_id), None
    )


def _item_of(run: Any, maneuver_id: int, worker: int) -> BatchItem:
    """The outcome a finished run of the batch records."""
    if run.status == "failed":
        return BatchItem(maneuver_id, "failed", run.id, run.error, worker=worker)
    est = {e.parameter: e.value for e in run.estimates}
    sd = {e.parameter: e.std_error for e in run.estimates if e.std_error is not None}
    warns = tuple((run.result or {}).get("warnings") or ())
    return BatchItem(maneuver_id, "done", run.id, None, est, sd, worker=worker, warnings=warns)


def _died_message(run: Any, maneuver_id: int, cause: str) -> str:
    pid = getattr(run, "pid", None) if run is not None else None
    who = f"worker process {pid}" if pid else "the worker process"
    return f"{who} died while running maneuver {maneuver_id} ({cause})"


def _earlier_attempt(catalog: Catalog, maneuver_id: int, kw: Mapping[str, Any]):
    """A finished run of an earlier attempt at this maneuver in this batch (kept), or None
    after marking an attempt whose worker died failed."""
    from ftdb.models.base import utcnow

    with catalog.session() as s:
        run = _batch_run(s, maneuver_id, kw["tags"]["batch"])
        if run is None:
            return None
        if run.status in ("done", "warn", "failed"):
            return _item_of(run, maneuver_id, getattr(run, "pid", None) or 0)
        msg = _died_message(run, maneuver_id, "run again by Dask")
        run.status, run.error = "failed", f"{WorkerDiedError.__name__}: {msg}"
        run.finished_at = utcnow()
    return None


def _run_dask(
    catalog: Catalog,
    ids: Sequence[int],
    kw: dict[str, Any],
    *,
    workers: int,
    scheduler: str | None,
    plugins: Sequence[str],
    arrived: Callable[[BatchItem], None],
) -> int:
    """Every maneuver a task on a Dask cluster (``ftdb.parallel.cluster``); each outcome to
    ``arrived`` as it completes. A task whose worker died twice is failed from the catalog
    (``_lost``); the others run on. Returns the number of workers used."""
    from distributed import as_completed

    from ftdb.parallel import cluster, lost_cause, n_workers

    with cluster(workers, scheduler) as client:
        used = n_workers(client) or workers
        futures = {
            client.submit(_task, catalog.settings, mid, kw, tuple(plugins), pure=False,
                          key=f"ftdb-batch-{kw['tags']['batch']}-{mid}"): mid
            for mid in ids
        }  # fmt: skip
        try:
            for fut in as_completed(futures):
                mid = futures[fut]
                try:
                    arrived(fut.result())
                except Exception as exc:  # noqa: BLE001 - the task's worker died, or Dask failed
                    cause = lost_cause(exc) or f"{type(exc).__name__}: {exc}"
                    arrived(_lost(catalog, mid, kw, cause))
        finally:
            pending = [f for f in futures if not f.done()]
            for fut in pending:  # only when this process is interrupted
                fut.cancel()
                arrived(_lost(catalog, futures[fut], kw, "the batch was stopped"))
    return used


def run_batch(
    catalog: Catalog,
    maneuvers: str | Sequence[int],
    *,
    model: str = "short_period",
    method: str = "oe",
    workers: int = 1,
    scheduler: str | None = None,
    plugins: Sequence[str] = (),
    progress: Callable[[int, int, BatchItem], None] | None = None,
    **job: Any,
) -> BatchResult:
    """One ``run_derivatives`` run per maneuver of ``maneuvers`` (ids or a query string).

    ``workers`` > 1 runs each maneuver as a task on a local Dask cluster of that many
    processes; ``scheduler`` (or ``FTDB_SCHEDULER``) sends the tasks to a running Dask
    scheduler instead; otherwise (``workers=1``) the runs are made in this process.
    ``plugins`` are modules the workers import first (e.g. ones registering user models);
    ``job`` keywords go to ``run_derivatives`` (``bias_free``, ``absent``, ``fixed``,
    ``use_compatibility``, ``outputs``, ...). ``progress(done, total, item)`` is called in
    this process as each maneuver's result arrives. Returns the outcomes in query order: every
    maneuver done or failed, also when a worker process dies (that maneuver run once more,
    then failed with the cause; the others go on). Every run carries the batch's id in its
    parameters (``batch``).
    """
    from analysis.estimation import EstimationError
    from analysis.jobs.derivatives import check_request, import_plugins
    from analysis.jobs.derivatives_controls import check_controls
    from analysis.jobs.derivatives_plan import CONTROL_KEYS
    from analysis.jobs.lookup import resolve_maneuvers
    from ftdb.parallel import scheduler_address

    bad = sorted(set(job) - set(JOB_OPTIONS))
    if bad:
        raise EstimationError(f"run_batch: unknown option(s) {', '.join(bad)}")
    check_request(method=method)
    check_controls(method, {k: job.get(k) for k in CONTROL_KEYS})
    if workers < 1:
        raise EstimationError("run_batch: workers must be at least 1")
    try:
        address = scheduler_address(scheduler)
    except ValueError as exc:
        raise EstimationError(f"run_batch: {exc}") from None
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

    used = workers
    if (workers == 1 and address is None) or not ids:
        for mid in ids:
            arrived(_one(catalog, mid, kw, os.getpid()))
    else:
        used = _run_dask(catalog, ids, kw, workers=workers, scheduler=address, plugins=plugins,
                         arrived=arrived)  # fmt: skip
    return BatchResult(
        items=tuple(results[i] for i in ids), model=model, method=method, workers=used,
        wall_s=time.perf_counter() - t0,
    )  # fmt: skip
