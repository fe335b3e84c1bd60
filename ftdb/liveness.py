"""Runs that end: the heartbeat of a running analysis run and the sweep that marks a run whose
process died as ``abandoned``.

A job's :class:`ftdb.runs.RunRecorder` stores its process id and host on the run and refreshes
``heartbeat_at`` every :data:`HEARTBEAT_S` seconds from a daemon thread (:class:`Heartbeat`).
:func:`sweep_abandoned` (called by ``ftdb runs list/show/sweep``, the run listings of the API
and before a review) marks a ``running`` run abandoned when its process is gone from this host,
or when its heartbeat is older than :data:`STALE_AFTER_S` (a process on another host, or one
frozen). Times are the writers' clocks (UTC): hosts sharing a catalog keep their clocks in sync.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import Engine, select, update
from sqlalchemy.exc import DBAPIError

from ftdb.models import AnalysisRun, utcnow
from ftdb.settings import redact

log = logging.getLogger(__name__)

#: Seconds between two heartbeats of a running run.
HEARTBEAT_S = 10.0
#: A running run whose heartbeat is older than this [s] is abandoned (any host).
STALE_AFTER_S = 300.0


def this_host() -> str:
    """Where a run's process id means something: the host name, plus the PID namespace
    (``name#<inode>``) where Linux shows it, so that containers sharing a host name and a
    catalog never judge each other's process ids. The sweep checks ids only of this host."""
    name = socket.gethostname()
    try:
        return f"{name}#{os.stat('/proc/self/ns/pid').st_ino}"
    except OSError:
        return name


def pid_alive(pid: int) -> bool:
    """True when a process of that id exists on this host (signal 0 checks without sending)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by another user
        return True
    return _not_zombie(pid)


def _not_zombie(pid: int) -> bool:
    """False for a zombie (ended, not yet reaped by its parent); True when unknown."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


class Heartbeat:
    """A daemon thread refreshing one run's ``heartbeat_at`` until :meth:`stop`.

    A failed refresh (database locked, connection lost) is logged and retried at the next
    beat: the job goes on; a catalog that cannot be reached for STALE_AFTER_S abandons it.
    """

    def __init__(self, engine: Engine, run_id: int, interval: float = HEARTBEAT_S) -> None:
        self.engine, self.run_id, self.interval = engine, run_id, interval
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name=f"ftdb-run-{run_id}", daemon=True)

    def start(self) -> Heartbeat:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _beat(self) -> None:
        stmt = update(AnalysisRun).where(
            AnalysisRun.id == self.run_id, AnalysisRun.status == "running"
        )
        while not self._stop.wait(self.interval):
            try:
                with self.engine.begin() as conn:
                    conn.execute(stmt.values(heartbeat_at=utcnow()))
            except Exception as exc:  # noqa: BLE001 - a missed beat must not end the job
                url = self.engine.url.render_as_string(hide_password=False)
                log.warning("run %s: heartbeat not written (%s)", self.run_id, redact(exc, url))


def _aware(t: datetime | None) -> datetime | None:
    """SQLite gives naive datetimes back: they were written as UTC."""
    return t if t is None or t.tzinfo is not None else t.replace(tzinfo=UTC)


def abandon_reason(
    row: Any, *, now: datetime, host: str, stale_after: float = STALE_AFTER_S
) -> str | None:
    """Why a running run (``id, pid, host, heartbeat_at, started_at``) is abandoned, or None
    while its process may still be working."""
    if row.host == host and row.pid is not None and not pid_alive(int(row.pid)):
        return f"process {row.pid} on {row.host} ended while the run was running"
    last = _aware(row.heartbeat_at) or _aware(row.started_at)
    if last is not None and now - last > timedelta(seconds=stale_after):
        where = f"process {row.pid} on {row.host}" if row.pid is not None else "its process"
        return f"no heartbeat from {where} since {last.isoformat(timespec='seconds')}"
    return None


def _sqlstate(exc: DBAPIError) -> str | None:
    orig = getattr(exc, "orig", None)
    return getattr(orig, "sqlstate", None) or getattr(orig, "pgcode", None)


def sweep_abandoned(engine: Engine, *, stale_after: float = STALE_AFTER_S) -> list[dict[str, Any]]:
    """Mark every running run whose process died as abandoned (with the reason in ``error``);
    returns ``[{"id", "reason"}]`` of the runs marked. A run that finishes meanwhile keeps its
    status (the update only touches rows still running)."""
    cols = (AnalysisRun.id, AnalysisRun.pid, AnalysisRun.host, AnalysisRun.heartbeat_at,
            AnalysisRun.started_at)  # fmt: skip
    with engine.connect() as conn:
        running = conn.execute(select(*cols).where(AnalysisRun.status == "running")).all()
    if not running:
        return []
    now, host = utcnow(), this_host()
    marked = []
    for row in running:
        reason = abandon_reason(row, now=now, host=host, stale_after=stale_after)
        if reason is None:
            continue
        try:
            with engine.begin() as conn:
                done = conn.execute(
                    update(AnalysisRun)
                    .where(AnalysisRun.id == row.id, AnalysisRun.status == "running")
                    .values(status="abandoned", error=f"abandoned: {reason}", finished_at=now)
                ).rowcount
        except DBAPIError as exc:
            if _sqlstate(exc) != "42501":  # not "insufficient privilege"
                raise
            # a PostgreSQL login that may not write (a viewer): the next writer marks them
            log.info("runs sweep skipped: this login may not update analysis runs")
            return marked
        if done:
            marked.append({"id": row.id, "reason": reason})
    return marked
