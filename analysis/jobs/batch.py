"""Batch job: one derivatives run per maneuver of a query, in parallel worker processes.

``run_batch(catalog, "type=short_period aircraft=NAME", model="short_period", method="oe",
workers=2)`` resolves the maneuvers once in the calling process and hands them out in chunks
to ``workers`` processes (``concurrent.futures.ProcessPoolExecutor``; ``fork`` where the
platform has it, as it starts a worker without re-importing numpy, scipy and the package,
else ``spawn``). Each worker opens its own catalog connection from the catalog's settings
(a forked worker never touches the parent's connections), limits BLAS and OpenMP to one
thread (in the environment, read when a spawned worker imports numpy) and runs
``analysis.jobs.derivatives.run_derivatives`` on one maneuver at a time: every run is written
back by the worker as soon as it finishes (SQLite in WAL mode with a busy timeout,
``ftdb.db.make_engine``; PostgreSQL as it is). A maneuver that fails is recorded as a failed
run with its error (also when it fails before estimation starts, e.g. a missing channel) and
the batch goes on. The parent only receives a small summary per maneuver (no arrays), so it is
not a serialisation bottleneck. ``workers=1`` runs in the calling process (no pool).
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import Any

from ftdb.catalog import Catalog

__all__ = ["BatchItem", "BatchResult", "run_batch"]

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")  # fmt: skip
JOB_OPTIONS = ("model", "method", "bias_free", "absent", "fixed", "use_compatibility",
               "category", "outputs", "store_series", "f_in", "f_out",
               "moment_biases", "accel_position")  # fmt: skip


@dataclass(frozen=True)
class BatchItem:
    """The outcome of one maneuver: status done or failed, its run (failed runs too), the
    error text, the estimates and standard errors, and the job's wall and CPU time [s]."""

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
            "failed": self.n_failed,
            "throughput_per_s": self.throughput,
            "items": [asdict(i) for i in self.items],
            "estimates": self.estimate_summary(),
        }


def _record_failure(catalog: Catalog, maneuver_id: int, kw: Mapping[str, Any], exc: Exception):
    """Store a failed run for a maneuver that failed before its run started."""
    from ftdb.catalog import CatalogError
    from ftdb.runs import RunRecorder, maneuver_data

    try:
        inputs = [maneuver_data(catalog, maneuver_id)]
    except (CatalogError, OSError, ValueError):
        inputs = []  # e.g. no such maneuver, or its store file is unreadable
    params = {"maneuvers": [maneuver_id], "batch": True, "corrected": kw["use_compatibility"]}
    params.update({k: kw[k] for k in ("bias_free", "absent", "fixed", "outputs") if kw.get(k)})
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
    )  # fmt: skip


# -- worker process -----------------------------------------------------------------------
_WORKER: dict[str, Any] = {}


def _init_worker(settings: Any, plugins: Sequence[str], kw: dict[str, Any]) -> None:
    """Worker start: its own catalog connection, user-model modules imported."""
    from analysis.jobs.derivatives import import_plugins

    import_plugins(plugins)
    _WORKER.update(catalog=Catalog(settings), kw=kw, pid=os.getpid())


def _run_chunk(ids: Sequence[int]) -> list[BatchItem]:
    cat, kw, pid = _WORKER["catalog"], _WORKER["kw"], _WORKER["pid"]
    return [_one(cat, i, kw, pid) for i in ids]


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
    maneuver's result arrives. Returns the outcomes in query order.
    """
    from analysis.estimation import EstimationError
    from analysis.jobs.derivatives import METHODS, import_plugins
    from analysis.jobs.lookup import resolve_maneuvers

    bad = sorted(set(job) - set(JOB_OPTIONS))
    if bad:
        raise EstimationError(f"run_batch: unknown option(s) {', '.join(bad)}")
    if method not in METHODS:
        raise EstimationError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    if workers < 1:
        raise EstimationError("run_batch: workers must be at least 1")
    import_plugins(plugins)
    from analysis.estimation import available_models

    if model not in available_models():
        raise EstimationError(
            f"model must be one of {', '.join(available_models())}, not {model!r}"
        )
    kw: dict[str, Any] = {"model": model, "method": method, "use_compatibility": True, **job}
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
        import multiprocessing

        size = chunksize or max(1, min(4, len(ids) // (8 * workers)))
        if start_method is None:
            methods = multiprocessing.get_all_start_methods()
            start_method = "fork" if "fork" in methods else "spawn"
        ctx = multiprocessing.get_context(start_method)
        with _one_thread_env(), ProcessPoolExecutor(
            max_workers=min(workers, len(ids)), mp_context=ctx, initializer=_init_worker,
            initargs=(catalog.settings, tuple(plugins), kw),
        ) as pool:  # fmt: skip
            pending = {pool.submit(_run_chunk, chunk) for chunk in _chunks(ids, size)}
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    for item in fut.result():
                        arrived(item)
    return BatchResult(
        items=tuple(results[i] for i in ids), model=model, method=method, workers=workers,
        wall_s=time.perf_counter() - t0,
    )  # fmt: skip
