"""Segment a record: input events -> maneuvers with type, extent, trim, condition, quality.

``segment(t, channels, ...)`` takes one time base [s] and canonical SI channels on it and
returns frozen results; nothing here touches the catalog.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ingest.quality.result import Thresholds
from ingest.segmentation.classify import Classification, classify
from ingest.segmentation.condition import flight_condition
from ingest.segmentation.configuration import (
    ConfigurationInfo,
    match_configuration,
    measured_configuration,
)
from ingest.segmentation.events import EventConfig, InputEvent, find_events
from ingest.segmentation.quality import QualityThresholds, rate_quality
from ingest.segmentation.signals import FilledChannels, sample_interval

__all__ = ["DetectedManeuver", "Segmentation", "TrimSegment", "segment"]

TRIM_WINDOW = 5.0  # s of trim before the input used for the flight condition
TRIM_GUARD = 0.5  # s left out just before the input onset
JUMP_S = Thresholds().segment_gap_s  # s: a longer time step starts a new segment


@dataclass(frozen=True)
class TrimSegment:
    """The trim before a maneuver's input: times [s since record start]."""

    t_start: float
    t_end: float


@dataclass(frozen=True)
class DetectedManeuver:
    """A detected maneuver: extent and input window [s], labels, trim, condition, quality."""

    t_start: float
    t_end: float
    t_input_start: float
    t_input_end: float
    type: str
    input_type: str
    axis: str
    inputs: tuple[str, ...]
    trim: TrimSegment
    condition: Mapping[str, float | None]
    configuration: ConfigurationInfo | None
    quality: float
    quality_flags: tuple[str, ...]
    figures: Mapping[str, float] = field(default_factory=dict)
    end_reason: str = ""
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Segmentation:
    """Maneuvers in time order, their trims, and the input events that were not maneuvers."""

    maneuvers: tuple[DetectedManeuver, ...]
    trims: tuple[TrimSegment, ...]
    rejected: tuple[tuple[float, float, str], ...]
    notes: tuple[str, ...] = ()


def _overlaps(a0: float, a1: float, spans: Sequence[tuple[float, float]]) -> bool:
    return any(a0 < b1 and a1 > b0 for b0, b1 in spans)


def segment(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    *,
    configurations: Sequence[ConfigurationInfo] = (),
    preferred: Sequence[str] = (),
    declared: Sequence[tuple[float, float]] = (),
    limits: Mapping[str, tuple[float, float]] | None = None,
    events: EventConfig | None = None,
    thresholds: QualityThresholds | None = None,
    segments: Sequence[tuple[float, float]] | None = None,
) -> Segmentation:
    """Find, classify and rate the maneuvers of a record.

    t [s] (uniform within each segment), channels: canonical name -> SI array on t.
    ``configurations``: the aircraft's configurations, ``preferred``: names the sidecar/record
    gives. ``declared``: (t_start, t_end) of maneuvers already declared (sidecar/manual);
    detected maneuvers overlapping them are dropped. ``limits``: control name -> (min, max)
    for saturation. ``segments``: (t_first, t_last) [s] of the record's stretches between time
    jumps (``ftdb.store.record_segments``); ``t`` is also split where it jumps by more than
    ``JUMP_S`` (and 1.5 median steps). Each segment is segmented alone, so no maneuver spans
    a time jump.
    """
    t = np.asarray(t, dtype=np.float64)
    pieces = _pieces(t, segments)
    if len(pieces) <= 1:
        return _segment_piece(t, channels, configurations, preferred, declared, limits,
                              events, thresholds)  # fmt: skip
    parts = [
        _segment_piece(t[a:b], {c: np.asarray(v)[a:b] for c, v in channels.items()},
                       configurations, preferred, declared, limits, events, thresholds)
        for a, b in pieces
    ]  # fmt: skip
    first = ", ".join(f"{t[a]:.6g}-{t[b - 1]:.6g} s" for a, b in pieces[:5])
    more = f" and {len(pieces) - 5} more" if len(pieces) > 5 else ""
    note = f"{len(pieces)} segments between time jumps, each segmented alone: {first}{more}"
    return Segmentation(
        tuple(m for p in parts for m in p.maneuvers),
        tuple(m for p in parts for m in p.trims),
        tuple(r for p in parts for r in p.rejected),
        tuple(dict.fromkeys([note, *(n for p in parts for n in p.notes)])),
    )


def _pieces(t: np.ndarray, segments: Sequence[tuple[float, float]] | None) -> list[tuple[int, int]]:
    """[start, stop) sample ranges of the segments of ``t``: split at the given segments'
    starts and where ``t`` jumps (steps over ``JUMP_S`` and 1.5 median steps)."""
    n = len(t)
    if n < 3:
        return [(0, n)]
    d = np.diff(t)
    cuts = set((np.flatnonzero(d > max(JUMP_S, 1.5 * float(np.median(d)))) + 1).tolist())
    for a, _b in segments or ():
        i = int(np.searchsorted(t, a - 1e-9))
        if 0 < i < n:
            cuts.add(i)
    edges = [0, *sorted(cuts), n]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def _segment_piece(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    configurations: Sequence[ConfigurationInfo],
    preferred: Sequence[str],
    declared: Sequence[tuple[float, float]],
    limits: Mapping[str, tuple[float, float]] | None,
    events: EventConfig | None,
    thresholds: QualityThresholds | None,
) -> Segmentation:
    """:func:`segment` of one stretch of ``t`` without time jumps."""
    n = len(t)
    if n < 10:
        return Segmentation((), (), (), ("record too short to segment",))
    dt = sample_interval(t)
    filled = FilledChannels(channels)
    evs, tracks = find_events(t, channels, events)
    out: list[DetectedManeuver] = []
    rejected: list[tuple[float, float, str]] = []
    notes: list[str] = []
    prev_end = 0
    for ev in evs:
        if not ev.accepted:
            rejected.append((float(t[ev.i_onset]), float(t[min(ev.i_end, n - 1)]), ev.end_reason))
            continue
        cls = classify(ev, tracks, t, channels, dt=dt, filled=filled)
        if cls is None:
            rejected.append(
                (float(t[ev.i_onset]), float(t[min(ev.i_end, n - 1)]), "closed-loop throttle")
            )
            continue
        m = _maneuver(t, channels, ev, cls, prev_end, dt, configurations, preferred, limits,
                      thresholds, filled)  # fmt: skip
        if _overlaps(m.t_start, m.t_end, declared):
            rejected.append((m.t_start, m.t_end, "overlaps a declared maneuver"))
            continue
        out.append(m)
        notes.extend(m.notes)
        prev_end = ev.i_end
    return Segmentation(tuple(out), tuple(m.trim for m in out), tuple(rejected),
                        tuple(dict.fromkeys(notes)))  # fmt: skip


def _maneuver(
    t: np.ndarray,
    ch: Mapping[str, np.ndarray],
    ev: InputEvent,
    cls: Classification,
    prev_end: int,
    dt: float,
    configurations: Sequence[ConfigurationInfo],
    preferred: Sequence[str],
    limits: Mapping[str, tuple[float, float]] | None,
    thresholds: QualityThresholds | None,
    filled: FilledChannels,
) -> DetectedManeuver:
    n = len(t)
    if cls.i_onset is not None:
        ev = replace(ev, i_onset=cls.i_onset)
    i_start = max(0, ev.i_onset - int(round(cls.preroll / dt)))
    i_end = min(n - 1, ev.i_end)
    g1 = max(0, ev.i_onset - int(round(TRIM_GUARD / dt)))
    g0 = max(prev_end + int(round(0.5 / dt)) if prev_end else 0,
             ev.i_onset - int(round(TRIM_WINDOW / dt)))  # fmt: skip
    g0 = min(g0, g1)
    cond_measured = measured_configuration(ch, g0, g1) if g1 > g0 else {}
    cfg, note = match_configuration(configurations, cond_measured, preferred=preferred)
    cond = flight_condition(ch, g0, g1 if g1 > g0 else g0 + 1,
                            mass=cfg.mass if cfg else None, cg_mac=cfg.cg_mac if cfg else None,
                            fuel=cfg.fuel if cfg else None)  # fmt: skip
    score, flags, fig = rate_quality(
        t, ch, mtype=cls.type, axis=cls.axis, inputs=ev.inputs, baseline=ev.baseline,
        i_trim=(g0, g1), i_input=(ev.i_onset, ev.i_input_end), i_man=(i_start, i_end + 1),
        limits=limits, thresholds=thresholds, dt=dt, filled=filled,
    )  # fmt: skip
    return DetectedManeuver(
        t_start=float(t[i_start]),
        t_end=float(t[i_end]),
        t_input_start=float(t[ev.i_onset]),
        t_input_end=float(t[ev.i_input_end]),
        type=cls.type,
        input_type=cls.input_type,
        axis=cls.axis,
        inputs=ev.inputs,
        trim=TrimSegment(float(t[g0]), float(t[g1])),
        condition=cond,
        configuration=cfg,
        quality=score,
        quality_flags=flags,
        figures={**cls.figures, **fig},
        end_reason=ev.end_reason,
        notes=(note,) if note else (),
    )
