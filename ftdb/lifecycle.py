"""Correcting the catalog: delete records and flights, move a record to another flight,
aircraft or configuration. Each change needs an editor (not a viewer) and goes to the audit
log with who did what.

Deleting a record removes its channels, store-file rows, checks and maneuvers (their test-point
matches go with them); the Parquet files stay until `ftdb store gc` (a newer version of the
same file may share them). Analysis runs are never deleted: when a run used one of the
maneuvers the deletion is refused unless ``orphan_runs``, and then the run keeps its input
row with the data hash, the ids set NULL and ``removed`` saying which maneuver of which record
was deleted, by whom and when.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from ftdb.catalog import Catalog, RequestError
from ftdb.models import (
    Aircraft,
    CheckResult,
    Configuration,
    Estimate,
    Flight,
    Maneuver,
    Record,
    RunInput,
    utcnow,
)


@dataclass(frozen=True)
class DeletePlan:
    """What a deletion removes (or removed): ids and counts; ``runs``: run id -> the ids of
    its input maneuvers that go."""

    records: tuple[int, ...]
    flights: tuple[int, ...] = ()
    maneuvers: int = 0
    checks: int = 0
    runs: dict[int, list[int]] = field(default_factory=dict)
    done: bool = False

    def summary(self) -> str:
        """One line: what goes and what happens to the runs."""
        parts = []
        if self.flights:
            parts.append(f"{len(self.flights)} flight(s) {_ids(self.flights)}")
        parts.append(f"{len(self.records)} record(s) {_ids(self.records)}")
        parts.append(f"{self.maneuvers} maneuver(s), {self.checks} check(s)")
        text = ("deleted " if self.done else "would delete ") + ", ".join(parts)
        if self.runs:
            text += f"; runs {_ids(self.runs)} keep their inputs marked removed"
        return text


def _ids(ids: Iterable[int]) -> str:
    return ", ".join(str(i) for i in sorted(ids))


def _records(s: Session, record_ids: Sequence[int]) -> list[Record]:
    rows = s.scalars(select(Record).where(Record.id.in_(list(record_ids)))).all()
    missing = sorted(set(record_ids) - {r.id for r in rows})
    if missing:
        raise RequestError(f"no record {_ids(missing)} (see `ftdb records list --all-versions`)")
    return sorted(rows, key=lambda r: r.id)


def _used_by_runs(s: Session, record_ids: Sequence[int]) -> dict[int, list[int]]:
    """run id -> ids of the records' maneuvers (or the records) it used."""
    man = select(Maneuver.id).where(Maneuver.record_id.in_(record_ids))
    q = select(RunInput.run_id, RunInput.maneuver_id, RunInput.record_id).where(
        RunInput.maneuver_id.in_(man) | RunInput.record_id.in_(record_ids)
    )
    out: dict[int, list[int]] = {}
    for run_id, mid, rid in s.execute(q).tuples():
        out.setdefault(run_id, []).append(mid if mid is not None else rid)
    return out


def _plan(s: Session, records: list[Record], flights: Sequence[int] = ()) -> DeletePlan:
    ids = [r.id for r in records]
    n_m = s.scalar(select(func.count()).where(Maneuver.record_id.in_(ids))) or 0
    n_c = s.scalar(select(func.count()).where(CheckResult.record_id.in_(ids))) or 0
    return DeletePlan(tuple(ids), tuple(flights), n_m, n_c, _used_by_runs(s, ids))


def _refuse_runs(plan: DeletePlan, orphan_runs: bool) -> None:
    if plan.runs and not orphan_runs:
        raise RequestError(
            f"runs {_ids(plan.runs)} used maneuvers of record(s) {_ids(plan.records)}; "
            "use --orphan-runs to delete anyway (the runs stay, their inputs marked removed)"
        )


def _remove(catalog: Catalog, s: Session, records: list[Record], user: str) -> None:
    """Delete the records and what hangs off them; mark the run inputs; audit each record."""
    ids = [r.id for r in records]
    at = utcnow().isoformat(timespec="seconds")
    man = {m.id: m for m in s.scalars(select(Maneuver).where(Maneuver.record_id.in_(ids)))}
    by_id = {r.id: r for r in records}
    inputs = s.scalars(
        select(RunInput).where(RunInput.maneuver_id.in_(list(man)) | RunInput.record_id.in_(ids))
    ).all()
    for ri in inputs:
        m = man.get(ri.maneuver_id) if ri.maneuver_id is not None else None
        rec = by_id.get(m.record_id if m is not None else ri.record_id)
        what = f"maneuver {m.id} ({m.type} {m.t_start:.2f}-{m.t_end:.2f} s) of " if m else ""
        ri.removed = (
            f"{what}record {rec.id if rec else ri.record_id} "
            f"({rec.source_name if rec else '?'} v{rec.version if rec else '?'}) "
            f"deleted by {user} at {at}"
        )
        ri.maneuver_id = None
        ri.record_id = None
    s.flush()
    if man:
        s.execute(
            update(Estimate).where(Estimate.maneuver_id.in_(list(man))).values(maneuver_id=None)
        )
    s.execute(delete(CheckResult).where(CheckResult.record_id.in_(ids)))
    s.execute(delete(Maneuver).where(Maneuver.record_id.in_(ids)))
    runs = sorted({ri.run_id for ri in inputs})
    for rec in records:
        n_man = sum(1 for m in man.values() if m.record_id == rec.id)
        catalog.audit(s, "record", rec.id, "delete", {
            "source": rec.source_name, "sha256": rec.sha256, "version": rec.version,
            "flight_id": rec.flight_id, "maneuvers": n_man, "runs_marked": runs,
        }, user=user)  # fmt: skip
        s.delete(rec)  # channels and store-file rows go with it (ORM cascade)
    s.flush()


def delete_records(catalog: Catalog, record_ids: Sequence[int], **kw: Any) -> DeletePlan:
    """Delete records (see the module docstring). Keywords: ``orphan_runs``, ``dry_run``
    (only say what would go), ``user``."""
    return _delete(catalog, "record", record_ids, **kw)


def delete_flights(catalog: Catalog, flight_ids: Sequence[int], **kw: Any) -> DeletePlan:
    """Delete flights with all their records, as ``delete_records`` does."""
    return _delete(catalog, "flight", flight_ids, **kw)


def _delete(
    catalog: Catalog,
    entity: str,
    ids: Sequence[int],
    *,
    orphan_runs: bool = False,
    dry_run: bool = False,
    user: str | None = None,
) -> DeletePlan:
    with catalog.session() as s:
        u = catalog.require_editor(s, user)
        flights: Sequence[Flight] = []
        if entity == "flight":
            flights = s.scalars(select(Flight).where(Flight.id.in_(list(ids)))).all()
            missing = sorted(set(ids) - {f.id for f in flights})
            if missing:
                raise RequestError(f"no flight {_ids(missing)} (see `ftdb flights list`)")
            fids = [f.id for f in flights]
            records = list(s.scalars(select(Record).where(Record.flight_id.in_(fids))).all())
        else:
            records = _records(s, ids)
        plan = _plan(s, records, sorted(f.id for f in flights))
        _refuse_runs(plan, orphan_runs)
        if dry_run:
            return plan
        _remove(catalog, s, records, u.name)
        for f in flights:
            catalog.audit(s, "flight", f.id, "delete", {
                "aircraft_id": f.aircraft_id, "sortie": f.sortie, "records": plan.records,
            }, user=u.name)  # fmt: skip
            s.delete(f)
    return replace(plan, done=True)


# -- moving a record ----------------------------------------------------------------------

# (session, record, its aircraft, the record's configuration or None, maneuvers) ->
# {maneuver id: {"configuration_id": ..., "mass": ..., "cg_mac": ...}}: how ingest re-derives
# the configuration-dependent fields of the maneuvers (ftdb imports no ingest code).
Derive = Callable[[Session, Record, Aircraft, Configuration | None, list[Maneuver]],
                  dict[int, dict[str, Any]]]  # fmt: skip

DERIVED_FIELDS = ("configuration_id", "mass", "cg_mac")


def _target_flight(
    catalog: Catalog, s: Session, rec: Record, aircraft: str | None, flight: str | None
) -> Flight | None:
    """The flight the record goes to (None: it stays where it is)."""
    if flight is not None and flight.isdigit() and aircraft is None:
        fl = s.get(Flight, int(flight))
        if fl is None:
            raise RequestError(f"no flight {flight} (see `ftdb flights list`)")
        return fl
    if aircraft is None and flight is None:
        return None
    current = s.get(Flight, rec.flight_id) if rec.flight_id is not None else None
    if aircraft is not None:
        ac = catalog.aircraft(s, aircraft)
    elif current is not None:
        ac = s.get(Aircraft, current.aircraft_id)
    else:
        raise RequestError(f"record {rec.id} has no flight: give --aircraft with --flight SORTIE")
    sortie = flight if flight is not None else (current.sortie if current is not None else None)
    if sortie is None:
        raise RequestError(f"record {rec.id} has no flight: give --flight SORTIE with --aircraft")
    if flight is not None and flight.isdigit():
        fl = s.get(Flight, int(flight))
        if fl is None or fl.aircraft_id != ac.id:
            raise RequestError(f"flight {flight} is not a flight of aircraft {ac.name!r}")
        return fl
    return catalog.get_or_create_flight(s, ac, sortie)


def set_record(
    catalog: Catalog,
    record_id: int,
    *,
    aircraft: str | None = None,
    flight: str | None = None,
    configuration: str | None = None,
    derive: Derive | None = None,
    user: str | None = None,
) -> dict[str, Any]:
    """Move a record to another flight (``flight``: an id, or a sortie of ``aircraft`` or of
    the record's aircraft, created when new) or aircraft, or give it another configuration
    (a name of its aircraft's configurations); its maneuvers follow, and ``derive`` re-derives
    their configuration, mass and CG. Returns ``{"record": {field: [old, new]}, "maneuvers":
    {id: {field: [old, new]}}, "runs": [...], "notes": [...]}`` (the runs that used the
    maneuvers; a former flight left without records)."""
    if aircraft is None and flight is None and configuration is None:
        raise RequestError("give --aircraft, --flight or --configuration")
    with catalog.session() as s:
        u = catalog.require_editor(s, user)
        rec = s.get(Record, record_id)
        if rec is None:
            raise RequestError(f"no record {record_id} (see `ftdb records list`)")
        changes: dict[str, Any] = {}
        fl = _target_flight(catalog, s, rec, aircraft, flight)
        if fl is not None and fl.id != rec.flight_id:
            changes["flight_id"] = [rec.flight_id, fl.id]
            rec.flight_id = fl.id
        fl = s.get(Flight, rec.flight_id) if rec.flight_id is not None else None
        if fl is None:
            raise RequestError(f"record {record_id} has no flight: give --aircraft and --flight")
        ac = catalog.aircraft(s, fl.aircraft_id)
        meta = dict(rec.meta or {})
        cfg_id = meta.get("configuration_id")
        cfg = s.get(Configuration, cfg_id) if cfg_id is not None else None
        if configuration is not None:
            names = [c.name for c in ac.configurations]
            if configuration not in names:
                from ftdb.guards import unknown

                raise RequestError(unknown(f"configuration of {ac.name!r}", configuration, names))
            cfg = next(c for c in ac.configurations if c.name == configuration)
        elif cfg is not None and cfg.aircraft_id != ac.id:
            cfg = None  # a configuration of the former aircraft does not carry over
        if (cfg.id if cfg else None) != cfg_id:
            changes["configuration_id"] = [cfg_id, cfg.id if cfg else None]
            meta["configuration_id"] = cfg.id if cfg else None
            rec.meta = meta
        mans = list(s.scalars(select(Maneuver).where(Maneuver.record_id == rec.id)))
        derived = derive(s, rec, ac, cfg, mans) if derive is not None else {}
        m_changes: dict[int, dict[str, list[Any]]] = {}
        for m in mans:
            new = {"flight_id": fl.id, "aircraft_id": ac.id, **derived.get(m.id, {})}
            diff = {k: [getattr(m, k), v] for k, v in new.items() if getattr(m, k) != v}
            for k, (_, v) in diff.items():
                setattr(m, k, v)
            if diff:
                m_changes[m.id] = diff
        runs = sorted(set(s.scalars(
            select(RunInput.run_id).where(RunInput.maneuver_id.in_([m.id for m in mans]))
        )))  # fmt: skip
        notes = []
        old_flight = changes.get("flight_id", [None])[0]
        if old_flight is not None:
            s.flush()
            left = s.scalar(select(func.count()).where(Record.flight_id == old_flight))
            if not left:
                notes.append(f"flight {old_flight} has no record now (`ftdb flights delete`)")
        result = {"record": changes, "maneuvers": m_changes, "runs": runs, "notes": notes}
        if changes or m_changes:
            catalog.audit(s, "record", rec.id, "set", {
                **changes, "maneuvers": {str(k): v for k, v in m_changes.items()},
                "runs_using_maneuvers": runs,
            }, user=u.name)  # fmt: skip
        return result
