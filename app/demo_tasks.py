"""The demo's parallel tasks and the Dask cluster they run on.

``ftdb demo`` runs its CPU-heavy steps as ``dask.distributed`` tasks on a local cluster of
worker processes (one thread each): flying and writing each sortie (``fly``), the
compatibility check of a few maneuvers of a record (``compat``, through
``ingest.compatibility.step.run_on_record``) and each analysis run (``analyse``, through the
job's ``demo_run``). A task returns a small summary, never arrays. Workers open the catalog
from the calling catalog's settings (once per process); with ``workers=1`` the single worker
is a thread of the calling process and uses the calling catalog itself.
"""

from __future__ import annotations

import importlib
import logging
import os
import time
from collections.abc import Sequence
from typing import Any

from ftdb.catalog import Catalog
from ftdb.settings import Settings

MAX_WORKERS = 4
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
# Dask's background work kept small (CPU the demo's tasks need): no statistical profiler on
# the task threads, the event-loop tick and the resource and memory monitors less often
QUIET = {
    # Dask's default MALLOC_TRIM_THRESHOLD_ turns off glibc's dynamic mmap threshold: every
    # large numpy temporary is then mapped and unmapped, page-faulting on each use (the
    # compatibility fits took 1.5x the CPU time on a worker)
    "distributed.nanny.pre-spawn-environ": {k: 1 for k in THREAD_VARS},
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}
_CATALOGS: dict[tuple[str, str, str], Catalog] = {}


def default_workers() -> int:
    """Worker processes for the demo: the machine's cores, at most ``MAX_WORKERS``."""
    return max(1, min(MAX_WORKERS, os.cpu_count() or 1))


def _key(settings: Settings) -> tuple[str, str, str]:
    return (settings.url, settings.data, settings.user)


def worker_catalog(settings: Settings) -> Catalog:
    """The catalog of ``settings`` in this process (opened once, then reused)."""
    key = _key(settings)
    cat = _CATALOGS.get(key)
    if cat is None:
        cat = _CATALOGS[key] = Catalog(settings)
    return cat


def in_memory(url: str) -> bool:
    """Whether a catalog URL is an SQLite database in memory (no other process sees it)."""
    from sqlalchemy.engine import make_url

    u = make_url(url)
    return u.get_backend_name() == "sqlite" and u.database in (None, "", ":memory:")


def open_client(catalog: Catalog, workers: int) -> Any:
    """A ``distributed.Client`` on a new local cluster of ``workers`` processes (one thread
    each; ``workers=1``: one thread of this process, sharing ``catalog``). ``close_client``
    stops it."""
    import dask
    from distributed import Client, LocalCluster

    if workers < 1:
        raise ValueError(f"workers must be at least 1, not {workers}")
    if in_memory(catalog.settings.url):
        raise ValueError("the demo needs a catalog other processes can open (an SQLite file "
                         "or PostgreSQL), not SQLite in memory")  # fmt: skip
    if workers == 1:
        _CATALOGS[_key(catalog.settings)] = catalog
    # one thread of this process (in-process comms), or worker processes on the loopback;
    # the scheduler's HTTP routes (health, no dashboard without bokeh) on a free local port
    where = {"host": "127.0.0.1"} if workers > 1 else {}
    with dask.config.set(QUIET):
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=workers > 1,
            dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR, **where,
        )  # fmt: skip
        return Client(cluster, set_as_default=False)


def close_client(client: Any, catalog: Catalog) -> None:
    """Stop the client and cluster of ``open_client``."""
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()
    if _CATALOGS.get(_key(catalog.settings)) is catalog:
        del _CATALOGS[_key(catalog.settings)]


def fly(job: Any) -> Any:
    """Fly and write one demo sortie (``ftdb.sim.demo.write_flight``)."""
    from ftdb.sim.demo import write_flight

    return write_flight(job)


def compat(settings: Settings, record_id: int, maneuver_ids: Sequence[int]) -> dict[str, Any]:
    """The compatibility check of some maneuvers of a record, stored (one transaction);
    verdict counts and the time it took [s]."""
    from ingest.compatibility.step import run_on_record

    t0 = time.perf_counter()
    run = run_on_record(worker_catalog(settings), record_id, maneuver_ids=list(maneuver_ids))
    verdicts = [c["verdict"] for c in run.checks]
    return {
        "record_id": record_id,
        "maneuvers": list(maneuver_ids),
        "verdicts": {v: verdicts.count(v) for v in dict.fromkeys(verdicts)},
        "elapsed_s": time.perf_counter() - t0,
    }


def compat_joint(settings: Settings, record_id: int) -> dict[str, Any]:
    """The joint compatibility fit over a record's maneuvers (the profile's sharing rules:
    one wind over the flight, one value per sensor error), stored; as ``compat``."""
    from ingest.compatibility.joint_step import run_joint

    t0 = time.perf_counter()
    run = run_joint(worker_catalog(settings), record_ids=[record_id])
    verdicts = [c["verdict"] for c in run.checks]
    return {
        "record_id": record_id,
        "maneuvers": list(run.maneuvers),
        "joint": True,
        "verdicts": {v: verdicts.count(v) for v in dict.fromkeys(verdicts)},
        "elapsed_s": time.perf_counter() - t0,
    }


def analyse(settings: Settings, module: str, item: dict[str, Any], *_after: Any) -> dict[str, Any]:
    """One analysis run of a job's ``demo_plan`` (``module.demo_run``), stored; its summary
    with the time it took [s]. ``_after``: results of the tasks it waits for (unused)."""
    job = importlib.import_module(module)
    t0 = time.perf_counter()
    out = job.demo_run(worker_catalog(settings), item)
    out["elapsed_s"] = time.perf_counter() - t0
    return out
