"""The catalog side of segmentation: the post-ingest step and ``detect_record``.

Both read the record's channels onto the time base of its fastest rate group, run
:func:`ingest.segmentation.segment.segment` (each of the record's segments alone,
``ftdb.store.segments_of``), and store the maneuvers through
``ftdb.maneuvers.add_maneuvers`` with source ``auto``. Maneuvers declared in the sidecar or
labelled by a person (source ``sidecar``/``manual``) take precedence: a detected maneuver
overlapping one of them is not stored.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ingest.segmentation.configuration import ConfigurationInfo
from ingest.segmentation.events import CONTROLS
from ingest.segmentation.segment import DetectedManeuver, Segmentation, segment

__all__ = [
    "READ_CHANNELS",
    "DetectResult",
    "aircraft_configurations",
    "detect_record",
    "post_ingest_step",
    "read_record",
    "to_spec",
]

READ_CHANNELS = (
    *CONTROLS,
    "gear",
    "speed_brake",
    "p",
    "q",
    "r",
    "phi",
    "theta",
    "psi",
    "alpha",
    "beta",
    "alpha_vane",
    "beta_vane",
    "vtas",
    "vcas",
    "veas",
    "mach",
    "qbar",
    "h",
    "nz",
    "az",
    "fuel_mass",
)


@dataclass(frozen=True)
class DetectResult:
    """What ``detect_record`` did: maneuvers stored (as dicts), counts and notes."""

    record_id: int
    maneuvers: tuple[dict[str, Any], ...]
    replaced: int
    rejected: int
    notes: tuple[str, ...] = field(default_factory=tuple)


def aircraft_configurations(session: Any, aircraft_id: int | None) -> list[ConfigurationInfo]:
    """The aircraft's configurations, in catalog order, as segmentation matches them (none
    without an aircraft)."""
    from sqlalchemy import select

    from ftdb.models import Configuration

    if aircraft_id is None:
        return []
    rows = session.scalars(
        select(Configuration)
        .where(Configuration.aircraft_id == aircraft_id)
        .order_by(Configuration.id)
    ).all()
    out = []
    for c in rows:
        fuel = (c.extra or {}).get("fuel")
        out.append(ConfigurationInfo(c.id, c.name, float(c.flaps_deg or 0.0), str(c.gear),
                                     str(c.speed_brake), c.mass, c.cg_mac,
                                     None if fuel is None else float(fuel)))  # fmt: skip
    return out


def _limits(aircraft: Any) -> dict[str, tuple[float, float]]:
    """Control limits [SI] from the aircraft definition's ``[limits]`` table, if any."""
    if aircraft is None:
        return {}
    raw = (aircraft.definition or {}).get("limits", {})
    out = {}
    for k, v in raw.items():
        if isinstance(v, list | tuple) and len(v) == 2:
            out[str(k)] = (float(v[0]), float(v[1]))
    return out


def to_spec(m: DetectedManeuver, index: int) -> Any:
    """The ``ftdb.maneuvers.ManeuverSpec`` of a detected maneuver (source ``auto``)."""
    from ftdb.maneuvers import ManeuverSpec

    return ManeuverSpec(
        t_start=m.t_start,
        t_end=m.t_end,
        type=m.type,
        input_type=m.input_type,
        axis=m.axis,
        source="auto",
        quality=round(m.quality, 3),
        quality_flags=m.quality_flags,
        condition=dict(m.condition),
        configuration_id=m.configuration.id if m.configuration is not None else None,
        name=f"auto {index + 1}: {m.type}",
    )


def _segment(
    t: np.ndarray,
    ch: Mapping[str, np.ndarray],
    session: Any,
    aircraft: Any,
    preferred: Sequence[str],
    declared: Sequence[tuple[float, float]],
    record: Any,
) -> Segmentation:
    from ftdb.store import segments_of

    cfgs = aircraft_configurations(session, aircraft.id if aircraft is not None else None)
    return segment(t, ch, configurations=cfgs, preferred=preferred, declared=declared,
                   limits=_limits(aircraft),
                   segments=segments_of(record.meta, record.duration))  # fmt: skip


def _preferred(configuration: Any, sidecar: Any) -> list[str]:
    names = []
    if configuration is not None:
        names.append(configuration.name)
    cfg = getattr(sidecar, "configuration", None)
    if isinstance(cfg, list):
        names += [str(c) for c in cfg]
    elif isinstance(cfg, str):
        names.append(cfg)
    elif isinstance(cfg, dict) and cfg.get("name"):
        names.append(str(cfg["name"]))
    return list(dict.fromkeys(names))


def post_ingest_step(ctx: Any) -> None:
    """Post-ingest step (``ingest.pipeline``): detect and store the record's maneuvers.

    A failure of detection is reported in the record notes and does not fail the ingest
    (``ftdb maneuvers detect`` can be re-run once fixed).
    """
    try:
        _post_ingest(ctx)
    except Exception as exc:  # noqa: BLE001 - the record must not be lost to detection
        ctx.notes.append(f"segmentation failed: {type(exc).__name__}: {str(exc)[:300]}")


def _post_ingest(ctx: Any) -> None:
    from ftdb.maneuvers import add_maneuvers

    if not any(c in ctx.channels for c in CONTROLS):
        ctx.notes.append("segmentation: no control channel (de, da, dr, throttle, df)")
        return
    duration = float(ctx.record.duration or 0.0)
    t, ch = ctx.read_window([c for c in READ_CHANNELS if c in ctx.channels], 0.0, duration + 1.0)
    if len(t) < 10:
        return
    declared = [(float(m.t_start), float(m.t_end)) for m in ctx.maneuvers]
    seg = _segment(t, ch, ctx.session, ctx.aircraft, _preferred(ctx.configuration, ctx.sidecar),
                   declared, ctx.record)  # fmt: skip
    specs = [to_spec(m, i) for i, m in enumerate(seg.maneuvers)]
    rows = add_maneuvers(ctx.session, ctx.record, specs, replace_auto=False)
    ctx.maneuvers.extend(rows)
    ctx.notes.append(f"segmentation: {len(rows)} maneuver(s) detected")
    ctx.notes.extend(f"segmentation: {n}" for n in seg.notes)


def read_record(catalog: Any, record_id: int, names: Sequence[str]):
    """(t [s], channels) of a record on the time base of its fastest group."""
    frames = catalog.read_channels(record_id, list(names))
    if not frames:
        return np.empty(0), {}
    host = max(frames, key=lambda g: len(frames[g]))
    t = np.asarray(frames[host].index, dtype=np.float64)
    out: dict[str, np.ndarray] = {}
    for g, df in frames.items():
        tg = np.asarray(df.index, dtype=np.float64)
        for c in df.columns:
            v = df[c].to_numpy(dtype=np.float64)
            if g == host:
                out[c] = v
            else:
                ok = np.isfinite(v)
                out[c] = (np.interp(t, tg[ok], v[ok], left=np.nan, right=np.nan)
                          if ok.sum() >= 2 else np.full(t.shape, np.nan))  # fmt: skip
    return t, out


def _sidecar_of(rec: Any) -> Any:
    """The record's sidecar (path kept in the record's meta at ingest), if still readable."""
    from pathlib import Path

    from ingest.sidecar import SidecarError, read_sidecar

    path = (rec.meta or {}).get("sidecar")
    if not path or not Path(path).is_file():
        return None
    try:
        return read_sidecar(path)
    except SidecarError:
        return None


def detect_record(catalog: Any, record_id: int, *, replace: bool = False) -> DetectResult:
    """Detect the maneuvers of an ingested record and store them (source ``auto``).

    Automatic maneuvers already stored are replaced when ``replace``; without it a record
    that has automatic maneuvers raises ``CatalogError``. Sidecar and manual maneuvers are
    kept, and detected maneuvers overlapping them are not stored.
    """
    from sqlalchemy import func, select

    from ftdb.catalog import CatalogError
    from ftdb.maneuvers import add_maneuvers
    from ftdb.models import Aircraft, Channel, Configuration, Flight, Maneuver, Record

    with catalog.session() as s:
        rec = s.get(Record, record_id)
        if rec is None:
            raise CatalogError(f"no record {record_id}")
        n_auto = s.scalar(
            select(func.count()).where(Maneuver.record_id == record_id, Maneuver.source == "auto")
        )
        if n_auto and not replace:
            raise CatalogError(
                f"record {record_id} has {n_auto} automatic maneuver(s); use --replace"
            )
        have = set(s.scalars(select(Channel.name).where(Channel.record_id == record_id)).all())
        declared = [
            (float(a), float(b))
            for a, b in s.execute(
                select(Maneuver.t_start, Maneuver.t_end).where(
                    Maneuver.record_id == record_id, Maneuver.source != "auto"
                )
            ).all()
        ]
        flight = s.get(Flight, rec.flight_id) if rec.flight_id is not None else None
        aircraft = s.get(Aircraft, flight.aircraft_id) if flight is not None else None
        cfg_id = (rec.meta or {}).get("configuration_id")
        cfg = s.get(Configuration, cfg_id) if cfg_id is not None else None
        sidecar = _sidecar_of(rec)
    if not have & set(CONTROLS):
        raise CatalogError(f"record {record_id} has no control channel (de, da, dr, throttle)")
    t, ch = read_record(catalog, record_id, [c for c in READ_CHANNELS if c in have])
    with catalog.session() as s:
        rec = s.get(Record, record_id)
        seg = _segment(t, ch, s, aircraft, _preferred(cfg, sidecar), declared, rec)
        specs = [to_spec(m, i) for i, m in enumerate(seg.maneuvers)]
        rows = add_maneuvers(s, rec, specs, replace_auto=True)
        stored = tuple(
            {
                "id": r.id,
                "t_start": r.t_start,
                "t_end": r.t_end,
                "type": r.type,
                "input_type": r.input_type,
                "axis": r.axis,
                "quality": r.quality,
                "quality_flags": list(r.quality_flags or []),
                "mach": r.mach,
                "altitude": r.altitude,
                "configuration_id": r.configuration_id,
            }
            for r in rows
        )
        catalog.audit(s, "record", record_id, "detect_maneuvers",
                      {"stored": len(rows), "replaced": int(n_auto or 0)})  # fmt: skip
    return DetectResult(record_id, stored, int(n_auto or 0), len(seg.rejected), seg.notes)
