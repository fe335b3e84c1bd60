"""Bulk ingest on Dask distributed: one task per file, each a whole ``ingest_path`` on a worker.

``ingest_parallel(catalog, paths, workers=2)`` finds the files as ``ingest_paths`` does and
ingests each as a task on a local Dask cluster of ``workers`` processes, or on the scheduler
given by ``scheduler=`` / ``FTDB_SCHEDULER`` (``ftdb.parallel``). Every worker opens the
catalog from the calling catalog's settings and writes its record in one transaction, as a
serial ingest does: a failed file leaves catalog and store unchanged, the others go on. On
SQLite the writers take turns (WAL with a busy timeout); PostgreSQL takes them at once. A
file whose worker dies is failed with the cause (after one more attempt on another worker).
Results come back in the order of the files.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from ftdb.permissions import check as check_permission
from ingest.options import IngestResult

FileDone = Callable[[int, int, IngestResult], None]


def _task(settings: Any, path: str, kwargs: dict[str, Any]) -> IngestResult:
    """One file on a worker: the worker's catalog, then the serial ingest of that file."""
    from ftdb.parallel import worker_catalog
    from ingest.pipeline import ingest_paths

    (result,) = ingest_paths(worker_catalog(settings), [path], **kwargs)
    return dataclasses.replace(result, check_results=())  # the summary only, no arrays


def ingest_parallel(
    catalog: Any,
    paths: Iterable[str | Path],
    *,
    workers: int = 2,
    scheduler: str | None = None,
    done: FileDone | None = None,
    **kwargs: Any,
) -> list[IngestResult]:
    """Ingest the files under ``paths`` as Dask tasks; ``kwargs`` as for ``ingest_paths``
    (aircraft, flight, profile, config, force, fmt). ``done(n_done, n_files, result)`` is
    called here as each file's result arrives."""
    from distributed import as_completed

    from ftdb.parallel import cluster, lost_cause
    from ingest.pipeline import iter_files

    check_permission(catalog, "ingest")  # a viewer is refused before any file is read
    files = [str(f) for f in iter_files(paths)]
    if not files:
        return []
    results: dict[str, IngestResult] = {}
    with cluster(workers, scheduler) as client:
        futures = {
            client.submit(_task, catalog.settings, f, kwargs, pure=False, key=f"ftdb-ingest-{i}"): f
            for i, f in enumerate(files)
        }
        t0 = time.perf_counter()
        for fut in as_completed(futures):
            f = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - the file's worker died, or Dask failed
                cause = lost_cause(exc) or f"{type(exc).__name__}: {exc}"
                res = IngestResult(f, "failed", error=f"{f}: not ingested: {cause}",
                                   elapsed_s=time.perf_counter() - t0)  # fmt: skip
            results[f] = res
            if done is not None:
                done(len(results), len(files), res)
    return [results[f] for f in files]
