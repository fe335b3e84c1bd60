"""Store leases: a running writer announces that it writes files, so gc leaves them alone.

An ingest, an analysis run (``ftdb.runs.RunRecorder``) or a compatibility check takes a lease (a
``store_leases`` row, committed at once in a transaction of its own; ``Catalog.store_lease``)
before it writes its first store file and releases it after the catalog transaction that
references the files has committed or rolled back. While a lease is live, ``ftdb store gc``
keeps every unreferenced file modified since the lease started (less :data:`CLOCK_SLACK_S`, for
the clocks of other hosts and of an object store). A daemon thread renews the lease every
:data:`RENEW_S` seconds; a lease lapses when ``expires_at`` has passed (a killed holder:
:data:`TTL_S` after its last renewal) or at once when its holder was a process of this host that
is gone.
"""

from __future__ import annotations

import logging
import os
import threading
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from types import TracebackType

from sqlalchemy import Engine, delete, select, update
from sqlalchemy.exc import SQLAlchemyError

from ftdb.liveness import pid_alive, this_host
from ftdb.models import StoreLease, utcnow

log = logging.getLogger(__name__)

#: A lease not renewed for this long [s] has lapsed.
TTL_S = 600.0
#: Seconds between two renewals of a held lease.
RENEW_S = 60.0
#: Files modified up to this long [s] before a lease started count as its files.
CLOCK_SLACK_S = 120.0


def _aware(t: datetime) -> datetime:
    """SQLite gives naive datetimes back: they were written as UTC."""
    return t if t.tzinfo is not None else t.replace(tzinfo=UTC)


@dataclass(frozen=True)
class LeaseInfo:
    """A live lease as gc sees it."""

    id: int
    purpose: str
    holder: str
    host: str
    pid: int
    started_at: datetime
    expires_at: datetime


class StoreLeaseHolder:
    """Take, renew and release one lease (a context manager: taken at entry, released at
    exit whatever happened). A failed renewal is logged and retried: the writer goes on."""

    def __init__(
        self,
        engine: Engine,
        purpose: str,
        *,
        holder: str = "",
        ttl_s: float = TTL_S,
        renew_s: float = RENEW_S,
    ) -> None:
        self.engine, self.purpose, self.holder = engine, purpose[:300], holder[:100]
        self.ttl_s, self.renew_s = ttl_s, renew_s
        self.lease_id: int | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def take(self) -> StoreLeaseHolder:
        """Insert and commit the lease row; start renewing it. When the row cannot be written
        (a viewer's login on PostgreSQL, whose ingest is then refused by its own check; a
        locked database) the writer goes on unannounced, with a warning: gc's grace period
        still covers its files."""
        now = utcnow()
        try:
            self.lease_id = self._insert(now)
        except SQLAlchemyError as exc:
            log.warning("store lease not taken (%s); gc's grace period covers the files", exc)
            return self
        self._thread = threading.Thread(
            target=self._renew, name=f"ftdb-lease-{self.lease_id}", daemon=True
        )
        self._thread.start()
        return self

    def _insert(self, now: datetime) -> int:
        with self.engine.begin() as conn:
            return conn.execute(
                StoreLease.__table__.insert()
                .values(
                    purpose=self.purpose,
                    holder=self.holder,
                    host=this_host(),
                    pid=os.getpid(),
                    started_at=now,
                    expires_at=now + timedelta(seconds=self.ttl_s),
                )
                .returning(StoreLease.id)
            ).scalar_one()

    def _renew(self) -> None:
        stmt = update(StoreLease).where(StoreLease.id == self.lease_id)
        while not self._stop.wait(self.renew_s):
            try:
                with self.engine.begin() as conn:
                    conn.execute(stmt.values(expires_at=utcnow() + timedelta(seconds=self.ttl_s)))
            except Exception as exc:  # noqa: BLE001 - a missed renewal must not end the ingest
                log.warning("store lease %s not renewed (%s)", self.lease_id, exc)

    def release(self) -> None:
        """Stop renewing and delete the lease row (best effort: an unreleased lease lapses)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self.lease_id is None:
            return
        try:
            with self.engine.begin() as conn:
                conn.execute(delete(StoreLease).where(StoreLease.id == self.lease_id))
        except Exception as exc:  # noqa: BLE001 - it lapses at expires_at
            log.warning("store lease %s not released (%s); it lapses", self.lease_id, exc)
        self.lease_id = None

    def __enter__(self) -> StoreLeaseHolder:
        return self.take()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()


def live_leases(engine: Engine, *, now: datetime | None = None) -> list[LeaseInfo]:
    """The leases that protect files now: not expired, and not held by a process of this
    host that has ended. Lapsed leases are deleted on the way."""
    now = utcnow() if now is None else now
    host = this_host()
    with engine.connect() as conn:
        rows = conn.execute(select(StoreLease.__table__)).all()
    live, lapsed = [], []
    for r in rows:
        info = LeaseInfo(
            r.id, r.purpose, r.holder, r.host, r.pid, _aware(r.started_at), _aware(r.expires_at)
        )
        dead = info.host == host and info.pid > 0 and not pid_alive(info.pid)
        (lapsed if dead or info.expires_at <= now else live).append(info)
    if lapsed:
        try:
            with engine.begin() as conn:
                conn.execute(delete(StoreLease).where(StoreLease.id.in_([x.id for x in lapsed])))
        except Exception as exc:  # noqa: BLE001 - tidying only
            log.warning("lapsed store leases not deleted (%s)", exc)
    return live


def protect_since(leases: list[LeaseInfo]) -> float | None:
    """The time [s since the epoch] from which files are protected by ``leases`` (the oldest
    start less :data:`CLOCK_SLACK_S`), None without leases."""
    if not leases:
        return None
    return min(x.started_at for x in leases).timestamp() - CLOCK_SLACK_S
