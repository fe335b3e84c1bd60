"""Parallel tasks on Dask distributed: a local cluster, or a scheduler shared by a team.

``with cluster(workers=2) as client:`` starts a ``LocalCluster`` of ``workers`` processes
with one thread each (BLAS and OpenMP limited to one thread in them); ``cluster(scheduler=
"tcp://host:8786")`` (or ``FTDB_SCHEDULER``) connects to a running scheduler instead, whose
workers must have ftdb installed and reach the same catalog and store. A task opens its
catalog once per worker process with :func:`worker_catalog` from the settings it is given.

A worker process that dies (killed, out of memory) fails only the task it was running: the
scheduler runs that task once more on another worker (``ALLOWED_FAILURES``), then reports it
as lost (``distributed.KilledWorker``). Tasks are handed to a worker one at a time
(``worker-saturation`` 1.0), so a death never touches a task that had not started.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

SCHEDULER_ENV = "FTDB_SCHEDULER"
#: Times a task whose worker died is run again before it is reported lost.
ALLOWED_FAILURES = 1
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")  # fmt: skip

_CATALOGS: dict[tuple[str, str, str], Any] = {}


def scheduler_address(explicit: str | None = None) -> str | None:
    """The scheduler to use: ``explicit``, else ``FTDB_SCHEDULER``, else None (local)."""
    value = explicit or os.environ.get(SCHEDULER_ENV) or None
    if value is not None and "://" not in value:
        raise ValueError(f"scheduler {value!r}: give an address such as tcp://HOST:8786")
    return value


@contextmanager
def cluster(workers: int = 2, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: on a new local cluster of ``workers`` processes, or on the
    scheduler at ``scheduler`` / ``FTDB_SCHEDULER``. Closed (the local cluster stopped) on
    exit."""
    import dask
    from distributed import Client, LocalCluster

    address = scheduler_address(scheduler)
    settings = {
        "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
        "distributed.scheduler.worker-saturation": 1.0,
        "distributed.admin.system-monitor.gil.enabled": False,
    }
    with dask.config.set(settings):
        if address is not None:
            client = Client(address, timeout="20s")
            local = None
        else:
            if workers < 1:
                raise ValueError("workers must be at least 1")
            local = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # its HTTP routes on a free port, never 8787
                scheduler_kwargs={"dashboard": False},
                silence_logs=logging.ERROR,
                env={v: "1" for v in THREAD_VARS},
            )
            client = Client(local)
        try:
            yield client
        finally:
            client.close()
            if local is not None:
                local.close()


def worker_catalog(settings: Any) -> Any:
    """The catalog of ``settings`` in this process, opened once and then reused."""
    from ftdb.catalog import Catalog

    key = (settings.url, settings.data, getattr(settings, "user", ""))
    cat = _CATALOGS.get(key)
    if cat is None:
        cat = _CATALOGS[key] = Catalog(settings)
    return cat


def n_workers(client: Any) -> int:
    """Workers the client's scheduler has now."""
    return len(client.scheduler_info().get("workers", {}))


def lost_cause(exc: BaseException) -> str | None:
    """A short cause when ``exc`` says a task's worker died (KilledWorker), else None."""
    if type(exc).__name__ == "KilledWorker":
        return f"its worker process died {ALLOWED_FAILURES + 1} time(s) (Dask KilledWorker)"
    return None
