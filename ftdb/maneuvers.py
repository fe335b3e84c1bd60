"""Writing maneuvers to the catalog, and editing their labels with an audit trail."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from ftdb.catalog import Catalog, RequestError
from ftdb.guards import unknown
from ftdb.models import Estimate, Maneuver, Record, RunInput
from ftdb.vocab import AXES, INPUT_TYPES, MANEUVER_TYPES

CONDITION_FIELDS = (
    "altitude",
    "mach",
    "vcas",
    "vtas",
    "veas",
    "qbar",
    "alpha_trim",
    "load_factor",
    "mass",
    "cg_mac",
)


@dataclass(frozen=True)
class ManeuverSpec:
    """A maneuver to store: times [s since record start], labels, quality, flight condition (SI)."""

    t_start: float
    t_end: float
    type: str
    input_type: str = "none"
    axis: str = "none"
    source: str = "auto"
    quality: float | None = None
    quality_flags: tuple[str, ...] = ()
    condition: Mapping[str, float | None] = field(default_factory=dict)
    configuration_id: int | None = None
    name: str = ""


def validate_labels(type_: str | None, input_type: str | None, axis: str | None) -> None:
    """Raise RequestError for a label outside the controlled vocabularies (ftdb.vocab),
    naming the closest allowed one."""
    for value, vocab, what in (
        (type_, MANEUVER_TYPES, "maneuver type"),
        (input_type, INPUT_TYPES, "input type"),
        (axis, AXES, "axis"),
    ):
        if value is not None and value not in vocab:
            raise RequestError(unknown(what, value, vocab))


def add_maneuvers(
    s: Session, record: Record, specs: Iterable[ManeuverSpec], *, replace_auto: bool = True
) -> list[Maneuver]:
    """Store maneuvers of a record in the caller's transaction.

    With ``replace_auto`` the record's earlier automatic maneuvers are removed first; labels a
    person made (source manual) or a sidecar declared are kept, and so are automatic ones an
    analysis run used (``used_by_runs``): a spec overlapping one of those is not stored.
    """
    if replace_auto:
        kept = used_by_runs(s, record.id, source="auto")
        s.execute(
            delete(Maneuver).where(
                Maneuver.record_id == record.id,
                Maneuver.source == "auto",
                Maneuver.id.not_in(list(kept)),
            )
        )
        spans = [(m.t_start, m.t_end) for m in kept.values()]
        specs = [p for p in specs if not any(p.t_start < b and p.t_end > a for a, b in spans)]
    aircraft_id = record.flight.aircraft_id if record.flight is not None else None
    out = []
    for spec in specs:
        validate_labels(spec.type, spec.input_type, spec.axis)
        if not spec.t_end > spec.t_start:
            raise RequestError(f"maneuver {spec.type}: end {spec.t_end} s is not after start")
        m = Maneuver(
            record_id=record.id,
            flight_id=record.flight_id,
            aircraft_id=aircraft_id,
            t_start=float(spec.t_start),
            t_end=float(spec.t_end),
            type=spec.type,
            input_type=spec.input_type,
            axis=spec.axis,
            source=spec.source,
            quality=spec.quality,
            quality_flags=list(spec.quality_flags),
            configuration_id=spec.configuration_id,
            name=spec.name,
            **{k: _num(spec.condition.get(k)) for k in CONDITION_FIELDS},
        )
        s.add(m)
        out.append(m)
    s.flush()
    return out


def used_by_runs(s: Session, record_id: int, *, source: str | None = None) -> dict[int, Any]:
    """The record's maneuvers (of that source) that analysis runs used, by id: inputs of a
    run or the maneuver of an estimate."""
    used = (
        select(RunInput.maneuver_id)
        .where(RunInput.maneuver_id.is_not(None))
        .union(select(Estimate.maneuver_id).where(Estimate.maneuver_id.is_not(None)))
    )
    q = select(Maneuver).where(Maneuver.record_id == record_id, Maneuver.id.in_(used))
    if source is not None:
        q = q.where(Maneuver.source == source)
    return {m.id: m for m in s.scalars(q)}


def _num(v: Any) -> float | None:
    if v is None:
        return None
    f = float(v)
    return None if f != f else f  # NaN -> NULL


def relabel(
    catalog: Catalog,
    maneuver_id: int,
    *,
    type: str | None = None,
    input_type: str | None = None,
    axis: str | None = None,
    t_start: float | None = None,
    t_end: float | None = None,
    notes: str | None = None,
    user: str | None = None,
) -> dict[str, Any]:
    """Change a maneuver's labels or time range; the change goes to the audit log.

    Returns the changes as ``{field: [old, new]}``. The maneuver's source becomes ``manual``.
    """
    validate_labels(type, input_type, axis)
    if notes is not None:
        from ftdb.reviews import MAX_NOTES, check_text

        notes = check_text("notes", notes, MAX_NOTES)
    with catalog.session() as s:
        catalog.require_editor(s, user)
        m = s.get(Maneuver, maneuver_id)
        if m is None:
            raise RequestError(f"no maneuver {maneuver_id}")
        new = {
            "type": type,
            "input_type": input_type,
            "axis": axis,
            "t_start": t_start,
            "t_end": t_end,
            "notes": notes,
        }
        changes = {}
        for key, value in new.items():
            if value is not None and getattr(m, key) != value:
                changes[key] = [getattr(m, key), value]
                setattr(m, key, value)
        if not m.t_end > m.t_start:
            raise RequestError(f"maneuver {maneuver_id}: end {m.t_end} s is not after start")
        rec = s.get(Record, m.record_id)
        if rec is not None and rec.duration and m.t_end > rec.duration + 1e-6:
            raise RequestError(
                f"maneuver {maneuver_id}: end {m.t_end} s is past the record end {rec.duration} s"
            )
        if changes:
            if m.source != "manual":
                changes["source"] = [m.source, "manual"]
                m.source = "manual"
            catalog.audit(s, "maneuver", m.id, "relabel", changes, user=user)
        return changes
