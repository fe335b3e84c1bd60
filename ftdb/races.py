"""Concurrent writers. Rows several writers may create at once (a flight two ingests of the
same sortie need, an aircraft, a user): ``INSERT ... ON CONFLICT DO NOTHING`` on the row's
unique key, then read the row, so the second writer uses the first one's row instead of
failing on the constraint.

On PostgreSQL the losing INSERT waits for the winner's transaction and then does nothing (or
inserts, when the winner rolled back); on SQLite writers are serialised by the database lock
and the loser finds the winner's committed row. Other databases fall back to a SAVEPOINT
around the INSERT, retried once the row is visible.

A SQLite catalog that stays locked past its busy timeout raises
:class:`ftdb.catalog.DatabaseLocked` (:data:`LOCKED_ADVICE`, one line) instead of the
driver's error (:func:`advise_on_lock`, installed on every catalog's engine).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import Engine, event, inspect, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

ATTEMPTS = 3
LOCKED_ADVICE = (
    "database is locked: another process kept writing to the SQLite catalog past the busy "
    "timeout; retry, and use PostgreSQL for concurrent writers"
)


def advise_on_lock(engine: Engine) -> None:
    """On a SQLite engine, raise DatabaseLocked (one line with advice) for 'database is
    locked' instead of the driver's OperationalError with its statement."""
    if engine.dialect.name == "sqlite" and not event.contains(engine, "handle_error", _locked):
        event.listen(engine, "handle_error", _locked)


def _locked(ctx: Any) -> BaseException | None:
    if "database is locked" not in str(ctx.original_exception):
        return None
    from ftdb.catalog import DatabaseLocked

    return DatabaseLocked(LOCKED_ADVICE)


def _where(model: Any, values: Mapping[str, Any], keys: Sequence[str]) -> Any:
    return select(model).where(*(getattr(model, k) == values[k] for k in keys))


def insert_missing(
    s: Session, model: Any, values: Mapping[str, Any], keys: Sequence[str]
) -> tuple[Any, bool]:
    """The row of ``model`` whose unique ``keys`` equal those in ``values``: read, or inserted
    with ``values`` when absent. Returns ``(row, created)``; ``created`` is False when the row
    existed, also when another writer inserted it a moment before."""
    q = _where(model, values, keys)
    row = s.scalar(q)
    if row is not None:
        return row, False
    dialect = s.get_bind().dialect.name
    if dialect in ("sqlite", "postgresql"):
        if dialect == "sqlite":
            from sqlalchemy.dialects.sqlite import insert
        else:
            from sqlalchemy.dialects.postgresql import insert
        table = model.__table__
        column = inspect(model).columns  # attribute name -> Column (``meta`` -> "metadata")
        row_values = {column[k].name: v for k, v in values.items()}
        stmt = (
            insert(table)
            .values(row_values)
            .on_conflict_do_nothing(index_elements=[column[k].name for k in keys])
        )
        # RETURNING gives a row only when this INSERT added one (rowcount is not reliable
        # across drivers for ON CONFLICT DO NOTHING)
        created = s.execute(stmt.returning(*table.primary_key.columns)).first() is not None
        row = s.scalar(q.execution_options(populate_existing=True))
        if row is None:  # pragma: no cover - the conflicting row must be visible now
            raise RuntimeError(f"{model.__tablename__} {dict(values)}: not inserted, not found")
        return row, created
    return _savepoint_insert(s, model, values, q)


def _savepoint_insert(
    s: Session, model: Any, values: Mapping[str, Any], q: Any
) -> tuple[Any, bool]:
    """INSERT in a SAVEPOINT; on a unique violation read the other writer's row (retried)."""
    for attempt in range(ATTEMPTS):
        try:
            with s.begin_nested():
                row = model(**values)
                s.add(row)
                s.flush()
            return row, True
        except IntegrityError:
            row = s.scalar(q)
            if row is not None:
                return row, False
            if attempt == ATTEMPTS - 1:
                raise
    raise AssertionError("unreachable")  # pragma: no cover
