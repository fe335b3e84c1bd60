"""Maneuver classification from input axis, input shape and aircraft response (docs/domain.md §2).

Rules, first match wins (angles in rad, load factor nz = -az/g0, speed vtas [m/s]):

1. throttle input to idle, speed falling >= 8 %: ``slowdown``; to full then idle (or to full,
   speed rising >= 5 %): ``level_accel_decel`` (both with the altitude within 50 m); a
   throttle step/doublet/pulse not to a stop: ``thrust_input``; any other throttle-to-stop
   move is closed-loop flying (not a maneuver).
2. flap input: ``flap_input``.
3. aileron input banking beyond 15 deg to both sides, or a bank-to-bank shape:
   ``bank_to_bank``; bank above 30 deg to one side, growing, with nz above 1.5, over more
   than 15 s: ``windup_turn``.
4. elevator input, nz swinging over more than 0.8 for more than 10 s: ``roller_coaster``.
5. two or more of de/da/dr excited at once (each above its edge threshold and a fifth of
   the strongest, or swinging through trim 4 times by 3 hold thresholds, the main one not a
   doublet/3211/pulse/step), or a multisine shape, over more than 5 s: ``multisine``.
6. elevator: a pulse/step followed by more than 15 s of free response: ``phugoid``; a sweep:
   ``frequency_sweep``; otherwise ``short_period``.
7. aileron: ``aileron_roll`` (a sweep: ``frequency_sweep``).
8. rudder: a doublet: ``dutch_roll``; otherwise ``rudder_input``.

The maneuver starts ``PREROLL`` seconds before the input onset (ftdb.sim and flight-test
practice: 1 s of trim before an open-loop input, 2 s before a roller coaster or windup turn,
none before a throttle chop).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ftdb.atmosphere import G0
from ingest.segmentation.events import AXIS_OF, ControlTrack, InputEvent, _onset, _to_stop
from ingest.segmentation.shapes import Shape, recognise
from ingest.segmentation.signals import FilledChannels, moving_average, sample_interval

__all__ = ["PREROLL", "Classification", "classify"]

DEG = math.pi / 180.0
PREROLL = {"roller_coaster": 2.0, "windup_turn": 2.0, "slowdown": 0.0, "level_accel_decel": 0.0}
DEFAULT_PREROLL = 1.0
LEVEL_H = 50.0  # m: a slowdown or acceleration holds altitude within this range


@dataclass(frozen=True)
class Classification:
    """Vocabulary keys, pre-roll [s], input shapes per control and response figures."""

    type: str
    input_type: str
    axis: str
    preroll: float
    shapes: Mapping[str, Shape]
    figures: Mapping[str, float]
    i_onset: int | None = None  # input onset when it is not the event's (windup: roll-in)


def _resp(filled: FilledChannels, name: str, i0: int, i1: int, n: int) -> np.ndarray | None:
    hit = filled.get(name)
    if hit is None or hit[1]:
        return None
    return moving_average(hit[0][i0:i1], n)


def response_figures(
    t: np.ndarray,
    ch: Mapping[str, np.ndarray],
    i0: int,
    i1: int,
    *,
    dt: float | None = None,
    filled: FilledChannels | None = None,
) -> dict[str, float]:
    """nz range and extremes, bank extremes [rad], relative speed change, altitude change [m].

    ``dt``: the record's median sample interval [s] and ``filled``: its gap-filled channels,
    when the caller has them (computed here otherwise)."""
    dt = sample_interval(t) if dt is None else dt
    filled = FilledChannels(ch) if filled is None else filled
    n = max(1, int(round(0.5 / dt)))
    fig: dict[str, float] = {"duration": float(t[i1 - 1] - t[i0])}
    nz = _resp(filled, "nz", i0, i1, n)
    if nz is None and (az := _resp(filled, "az", i0, i1, n)) is not None:
        nz = -az / G0
    if nz is not None:
        fig.update(nz_min=float(nz.min()), nz_max=float(nz.max()))
    phi = _resp(filled, "phi", i0, i1, n)
    if phi is not None:
        third = max(1, len(phi) // 3)
        growth = float(abs(phi[-third:]).mean() - abs(phi[:third]).mean())
        fig.update(phi_max=float(phi.max()), phi_min=float(phi.min()), phi_growth=growth)
    v = _resp(filled, "vtas", i0, i1, n)
    if v is not None and v[0] > 1.0:
        fig.update(dv_rel=float((v[-1] - v[0]) / v[0]), v_rel_max=float(v.max() / v[0] - 1),
                   v_rel_min=float(v.min() / v[0] - 1))  # fmt: skip
    h = _resp(filled, "h", i0, i1, n)
    if h is not None:
        fig.update(dh=float(h[-1] - h[0]), h_range=float(np.ptp(h)))
    return fig


def _oscillating(
    event: InputEvent, tracks: Mapping[str, ControlTrack], i0: int, i1: int, dt: float
) -> list[str]:
    """Surfaces swinging through their trim value at least 4 times by more than 3 hold
    thresholds during the input window (inputs of a multisine, with or without edges)."""
    out = []
    for c in ("de", "da", "dr"):
        tr = tracks.get(c)
        if tr is None or i1 - i0 < 3:
            continue
        d = tr.smooth[i0:i1] - event.baseline[c]
        big = d[np.abs(d) > 3.0 * tr.hold_threshold]
        if len(big) and int(np.sum(np.diff(np.sign(big)) != 0)) >= 4:
            out.append(c)
    return out


def classify(
    event: InputEvent,
    tracks: Mapping[str, ControlTrack],
    t: np.ndarray,
    ch: Mapping[str, np.ndarray],
    *,
    dt: float | None = None,
    filled: FilledChannels | None = None,
) -> Classification | None:
    """The maneuver an accepted input event is, or None when it is not a maneuver.

    ``dt`` [s] and ``filled`` as in :func:`response_figures`."""
    dt = sample_interval(t) if dt is None else dt
    i0, i_in, i1 = event.i_onset, event.i_input_end, max(event.i_end, event.i_onset + 2)
    fig = response_figures(t, ch, i0, i1, dt=dt, filled=filled)
    shapes: dict[str, Shape] = {}
    for c in event.inputs:
        tr = tracks[c]
        w1 = min(len(t), i_in + int(round(0.5 / dt)))
        dev = tr.raw[i0:w1] - event.baseline[c]
        shapes[c] = recognise(dev, dt)
    strength = {c: shapes[c].amplitude / tracks[c].edge_threshold for c in event.inputs}
    primary = max(strength, key=strength.get)
    free = float(t[i1 - 1] - t[i_in])
    nz_span = fig.get("nz_max", 1.0) - fig.get("nz_min", 1.0)
    phi_big = max(abs(fig.get("phi_max", 0.0)), abs(fig.get("phi_min", 0.0)))

    def out(mtype: str, itype: str, axis: str) -> Classification:
        return Classification(mtype, itype, axis, PREROLL.get(mtype, DEFAULT_PREROLL), shapes,
                              {**fig, "free_response": free})  # fmt: skip

    if "throttle" in event.inputs and primary == "throttle" or event.inputs == ("throttle",):
        thr = tracks["throttle"]
        stops = [e for e in event.edges if e.channel == "throttle" and _to_stop(thr, e)]
        dv = fig.get("dv_rel", 0.0)
        if stops:
            ups = [e for e in stops if e.change > 0]
            downs = [e for e in stops if e.change < 0]
            if ups and downs and ups[0].i_on < downs[-1].i_on:
                return out("level_accel_decel", "step", "thrust")
            if fig.get("h_range", 0.0) > LEVEL_H:
                return None
            if downs and dv <= -0.08:
                return out("slowdown", "step", "thrust")
            if ups and fig.get("v_rel_max", 0.0) >= 0.05:
                return out("level_accel_decel", "step", "thrust")
            return None
        return out("thrust_input", shapes["throttle"].input_type, "thrust")
    if primary == "df":
        return out("flap_input", shapes["df"].input_type, "flap")
    both = fig.get("phi_max", 0.0) > 15 * DEG and fig.get("phi_min", 0.0) < -15 * DEG
    if primary == "da" and (both or shapes["da"].input_type == "bank_to_bank"):
        return out("bank_to_bank", "bank_to_bank", "roll")
    if phi_big > 30 * DEG and fig.get("nz_max", 1.0) > 1.5 and fig["duration"] > 15.0 \
            and fig.get("phi_growth", 0.0) > 10 * DEG and not both:  # fmt: skip
        c = out("windup_turn", "ramp", "pitch")
        rolls = [e for e in event.edges if e.channel == "da"]
        if rolls and rolls[0].i_on > i0:  # the roll-in starts the windup, not a pitch transient
            return replace(c, i_onset=_onset(tracks["da"], rolls[0], dt))
        return c
    if primary == "de" and nz_span > 0.8 and fig["duration"] > 10.0 \
            and float(t[i_in] - t[i0]) > 8.0:  # fmt: skip
        return out("roller_coaster", "none", "pitch")
    top = strength[primary]
    surfaces = [c for c in event.inputs if c in ("de", "da", "dr")
                and strength[c] >= max(1.0, 0.2 * top)]  # fmt: skip
    osc = _oscillating(event, tracks, i0, i_in, dt)
    designed = shapes[primary].input_type in ("doublet", "3211", "pulse", "step", "bank_to_bank")
    multi = (
        len(surfaces) >= 2
        or shapes[primary].input_type == "multisine"
        or (len(osc) >= 2 and not designed)
    )
    if multi and float(t[i_in] - t[i0]) > 5.0:
        return out("multisine", "multisine", "multi")
    sh = shapes[primary]
    if primary == "de":
        if sh.input_type in ("pulse", "step") and free > 15.0:
            return out("phugoid", "pulse", "pitch")
        if sh.input_type == "sweep":
            return out("frequency_sweep", "sweep", "pitch")
        itype = sh.input_type if sh.input_type in ("doublet", "3211", "pulse", "step",
                                                   "multistep") else "multistep"  # fmt: skip
        return out("short_period", itype, "pitch")
    if primary == "da":
        if sh.input_type == "sweep":
            return out("frequency_sweep", "sweep", "roll")
        return out("aileron_roll", sh.input_type, "roll")
    if primary == "dr":
        if sh.input_type == "doublet":
            return out("dutch_roll", "doublet", "yaw")
        if sh.input_type == "sweep":
            return out("frequency_sweep", "sweep", "yaw")
        return out("rudder_input", sh.input_type, "yaw")
    return out("other", sh.input_type, AXIS_OF.get(primary, "none"))
