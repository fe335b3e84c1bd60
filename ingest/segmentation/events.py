"""Input events on the control channels and the extent of the maneuver each one starts.

An *input* is a cluster of fast control changes ("edges": a change of the 0.2 s moving
average over 0.3 s larger than ``edge_sigmas`` noise sigmas and a minimum amplitude) on
de, da, dr, throttle or df, edges closer than ``merge_gap`` belonging to one input. A control
is *held* during the maneuver when it shows no motion above the hold threshold from the
input onset (for an input axis: from its own last edge) until ``check_time`` after the last
edge. The maneuver ends when a held control moves again (the pilot or autopilot resumes
control: ftdb.sim's recovery), or after ``max_duration``. A cluster with the throttle not
held (closed-loop speed control: recoveries, transitions between test points) is not a
maneuver; without a throttle channel at least one control must be held.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ingest.segmentation.floors import still_floor
from ingest.segmentation.signals import (
    Edge,
    edges,
    fill_gaps,
    moving_average,
    noise_sigma,
    runs,
    shift_diff,
)

__all__ = ["AXIS_OF", "CONTROLS", "ControlTrack", "EventConfig", "InputEvent", "find_events"]

DEG = math.pi / 180.0
CONTROLS = ("de", "da", "dr", "throttle", "df")
LARGE_EDGE = 3.0
FROZEN = 2.0
AXIS_OF = {"de": "pitch", "da": "roll", "dr": "yaw", "throttle": "thrust", "df": "flap"}


def _d(**kw: float) -> dict[str, float]:
    return dict(kw)


@dataclass(frozen=True)
class EventConfig:
    """Thresholds of input detection (times in s, amplitudes in the control's SI unit)."""

    smooth: float = 0.2
    span: float = 0.3
    edge_sigmas: float = 12.0
    hold_sigmas: float = 6.0
    min_edge: Mapping[str, float] = field(
        default_factory=lambda: _d(
            de=0.2 * DEG, da=0.4 * DEG, dr=0.4 * DEG, throttle=0.04, df=1.0 * DEG
        )  # fmt: skip
    )
    min_hold: Mapping[str, float] = field(
        default_factory=lambda: _d(
            de=0.08 * DEG, da=0.1 * DEG, dr=0.1 * DEG, throttle=0.01, df=0.3 * DEG
        )  # fmt: skip
    )
    merge_gap: float = 4.5
    held_gap: float = 12.0
    check_time: float = 2.0
    settle_min: float = 0.5
    max_duration: float = 180.0
    quiet_before: float = 2.0
    depart_factor: float = 4.0
    steady_before: float = 0.4
    throttle_lag: float = 1.0
    min_input_snr: float = 4.0
    end_edge_factor: float = 2.0
    bank_trigger: float = 15.0 * DEG
    depart_time: float = 0.6


@dataclass(frozen=True)
class ControlTrack:
    """One control prepared for detection: smoothed values, change, thresholds, noise."""

    name: str
    raw: np.ndarray
    smooth: np.ndarray
    change: np.ndarray
    sigma: float
    edge_threshold: float
    hold_threshold: float
    change_sigma: float
    dropouts: np.ndarray
    edges: tuple[Edge, ...]

    @cached_property
    def active(self) -> np.ndarray:
        """Samples moving faster than the hold threshold (computed once)."""
        return np.abs(self.change) > self.hold_threshold

    @cached_property
    def edge_starts(self) -> list[int]:
        """``i_on`` of the edges, in order (for bisection)."""
        return [e.i_on for e in self.edges]

    def edges_from(self, i: int) -> tuple[Edge, ...]:
        """The edges starting at or after sample i."""
        return self.edges[bisect_left(self.edge_starts, i) :]


@dataclass(frozen=True)
class InputEvent:
    """A detected input and its maneuver extent (sample indices; end exclusive-ish)."""

    i_onset: int
    i_input_end: int
    i_end: int
    edges: tuple[Edge, ...]
    inputs: tuple[str, ...]
    held: tuple[str, ...]
    baseline: dict[str, float]
    end_reason: str
    accepted: bool


def prepare(t: np.ndarray, controls: Mapping[str, np.ndarray], cfg: EventConfig) -> dict:
    """ControlTrack per control present (NaN gaps interpolated, flagged in ``dropouts``)."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    n_s = max(1, int(round(cfg.smooth / dt)))
    k = max(1, int(round(cfg.span / (2 * dt))))
    out: dict[str, ControlTrack] = {}
    for c in CONTROLS:
        if c not in controls:
            continue
        u, bad = fill_gaps(controls[c])
        if bad.all():
            continue
        sig = noise_sigma(u)
        us = moving_average(u, n_s)
        ch = shift_diff(us, k)
        s_ch = sig * math.sqrt(2.0 / n_s)
        thr_e = max(cfg.edge_sigmas * s_ch, cfg.min_edge.get(c, 0.0))
        thr_h = max(cfg.hold_sigmas * s_ch, cfg.min_hold.get(c, 0.0))
        out[c] = ControlTrack(c, u, us, ch, sig, thr_e, thr_h, s_ch, bad,
                              tuple(edges(c, ch, thr_e, min_gap=k)))  # fmt: skip
    return out


def _median(x: np.ndarray) -> float:
    """np.median of a finite 1-D array (the same value, without its generic overhead)."""
    m = len(x)
    if m == 0:
        return float(np.median(x))
    h = m // 2
    if m % 2:
        return float(np.partition(x, h)[h])
    p = np.partition(x, (h - 1, h))
    return (float(p[h - 1]) + float(p[h])) / 2.0


def _first(mask: np.ndarray, lo: int, hi: int) -> int | None:
    lo, hi = max(lo, 0), min(hi, len(mask))
    if hi <= lo:
        return None
    idx = np.flatnonzero(mask[lo:hi])
    return None if len(idx) == 0 else lo + int(idx[0])


def find_events(
    t: np.ndarray, controls: Mapping[str, np.ndarray], cfg: EventConfig | None = None
) -> tuple[list[InputEvent], dict[str, ControlTrack]]:
    """Input events in time order (accepted maneuvers and rejected closed-loop clusters)."""
    cfg = cfg or EventConfig()
    tracks = prepare(t, controls, cfg)
    n = len(t)
    if n < 3 or not tracks:
        return [], tracks
    dt = float(np.median(np.diff(t)))
    gap = int(round(cfg.merge_gap / dt))
    chk = int(round(cfg.check_time / dt))
    n_s = max(1, int(round(cfg.smooth / dt)))
    k = max(1, int(round(cfg.span / (2 * dt))))
    margin = n_s + k
    quiet = int(round(cfg.quiet_before / dt))
    pre = int(round(cfg.steady_before / dt))
    long_gap = int(round(2.0 / dt))
    held_gap = int(round(cfg.held_gap / dt))
    lag = int(round(cfg.throttle_lag / dt))
    longest = int(round(cfg.max_duration / dt))
    active = {c: tr.active for c, tr in tracks.items()}
    all_edges = sorted((e for tr in tracks.values() for e in tr.edges), key=lambda e: e.i_on)
    all_starts = [e.i_on for e in all_edges]
    edge_span = max((e.i_off - e.i_on for e in all_edges), default=0)
    names = list(tracks)
    code = {c: q for q, c in enumerate(names)}
    on_a = np.array(all_starts, dtype=np.int64)
    off_a = np.array([e.i_off for e in all_edges], dtype=np.int64)
    ch_a = np.array([code[e.channel] for e in all_edges], dtype=np.int64)
    thr_a = np.array([tracks[c].edge_threshold for c in names], dtype=np.float64)
    abs_a = np.abs(np.array([e.change for e in all_edges], dtype=np.float64))
    rel_a = abs_a / thr_a[ch_a]  # edge size in edge thresholds
    small_a = abs_a < LARGE_EDGE * thr_a[ch_a]
    special = min(gap, long_gap)  # a gap past this needs the per-edge checks
    events: list[InputEvent] = []
    pos = 0
    i = 0
    while i < len(all_edges):
        e0 = all_edges[i]
        if e0.i_on < pos or not _can_start(tracks[e0.channel], e0, k, pre):
            i += 1
            continue
        start = i
        stop = _stop_edge(tracks, all_edges, i, gap)
        if stop is not None:
            i, e0 = stop, all_edges[stop]
            start = i
        onset = _onset(tracks[e0.channel], e0, dt)
        in_cl = {e0.channel}
        last = e0.i_off
        j = i + 1
        j_max = bisect_left(all_starts, onset + longest)  # no maneuver is longer than max_duration
        while j < j_max:
            # edges chained without any check: gap to the cluster end <= ``special`` and a
            # channel already in the cluster (or one joining within check_time of the onset)
            g = on_a[j:j_max] - np.maximum.accumulate(
                np.concatenate(([last], off_a[j : j_max - 1]))
            )
            big = np.flatnonzero(g > special)
            q = int(big[0]) if len(big) else j_max - j
            for c in names:
                if c in in_cl:
                    continue
                hit = np.flatnonzero(ch_a[j : j + q] == code[c])
                if len(hit) and on_a[j + hit[0]] - onset > chk:
                    q = int(hit[0])
            if q:
                last = max(last, int(off_a[j : j + q].max()))
                in_cl.update(names[x] for x in np.unique(ch_a[j : j + q]).tolist())
                j += q
                if j >= j_max:
                    break
            e = all_edges[j]
            if not (
                e.i_on - last <= gap
                or (
                    e.i_on - last <= held_gap
                    and _deflected(tracks, all_edges[i:j], onset, last, e.i_on, dt)
                )
            ):
                break
            if e.i_on - last > long_gap and _joint_start(tracks, e, dt):
                break  # several controls start together after a pause: the recovery
            if e.channel not in in_cl and e.i_on - onset > chk:
                # a control held since the onset starts moving: the pilot resumes control
                f = _first(active[e.channel], onset, e.i_off)
                if f is not None and f - onset > chk:
                    break
            in_cl.add(e.channel)
            last = max(last, e.i_off)
            j += 1
        keep = i + np.flatnonzero(_keep_leading(on_a, ch_a, rel_a, small_a, i, j, dt))
        cl = all_edges[i:j] if len(keep) == j - i else [all_edges[x] for x in keep.tolist()]
        i = j
        last = min(last, n - 1)
        if cl[0] is not e0:
            e0 = cl[0]
            onset = _onset(tracks[e0.channel], e0, dt)
        k_ch, k_off = ch_a[keep], off_a[keep]
        codes, first_at = np.unique(k_ch, return_index=True)
        inputs = tuple(names[codes[x]] for x in np.argsort(first_at).tolist())
        lo_b = max(0, onset - int(round(2.0 / dt)))
        hi_b = max(lo_b + 1, onset - int(round(0.2 / dt)))
        baseline = {c: _median(tr.raw[lo_b:hi_b]) for c, tr in tracks.items()}
        held = []
        for c in tracks:
            if c in inputs:
                lo = int(k_off[k_ch == code[c]].max()) + margin
                lo = _settled(tracks[c], cl, lo, lag, dt)
                hi = lo + chk
            else:
                lo, hi = onset, onset + chk
            if _first(active[c], lo, hi) is None and _frozen(tracks[c], lo, hi):
                held.append(c)
        ok = "throttle" in held if "throttle" in tracks else bool(held)
        thr = tracks.get("throttle")
        if ok and thr is not None and "throttle" not in inputs and _at_stop(thr, onset):
            ok = False
        why = "throttle not held" if "throttle" in tracks else "nothing held"
        if ok:  # the input must stand out of the trim activity (a throttle to a stop is exempt)
            stop = e0.channel == "throttle" and _to_stop(tracks["throttle"], e0)
            if not stop and _input_snr(tracks, cl, onset, last, dt) < cfg.min_input_snr:
                ok, why = False, "input within the trim activity"
        if ok:
            i_end, reason = _end(tracks, held, inputs, cl, onset, last, n, dt, cfg)
            e2 = _reverse_stop(tracks, cl, inputs, i_end, reason, dt)
            if e2 is not None:  # full throttle, then idle: level acceleration-deceleration
                cl.append(e2)
                last = e2.i_off
                i_end, reason = _end(tracks, held, inputs, cl, onset, last, n, dt, cfg)
            mine = {(e.channel, e.i_on) for e in cl}
            extra = [e for c in inputs for e in tracks[c].edges_from(last + 1)
                     if e.i_off + margin < i_end and (c, e.i_on) not in mine]  # fmt: skip
            cl = sorted([e for e in cl if e.i_on < i_end] + extra, key=lambda e: e.i_on)
            last = min(max(e.i_off for e in cl), n - 1)
        else:
            i_end, reason = last, why
        events.append(InputEvent(onset, last, i_end, tuple(cl), inputs, tuple(held), baseline,
                                 reason, ok))  # fmt: skip
        if ok:
            first = bisect_left(all_starts, i_end - edge_span)
            pos = _quiet_after(all_edges, i_end, quiet, first)
        else:  # not a maneuver: its later edges may still start one
            pos, i = e0.i_off, start + 1
    events += _bank_events(t, controls, tracks, events, cfg)
    events.sort(key=lambda e: e.i_onset)
    out: list[InputEvent] = []
    end = -quiet
    for e in events:
        if e.accepted and e.i_onset - end < quiet:
            e = replace(e, accepted=False, end_reason="starts as a maneuver ends (recovery)")
        if e.accepted:
            end = e.i_end
        out.append(e)
    return out, tracks


def _bank_events(
    t: np.ndarray,
    controls: Mapping[str, np.ndarray],
    tracks: Mapping[str, ControlTrack],
    events: list[InputEvent],
    cfg: EventConfig,
) -> list[InputEvent]:
    """Slow roll-ins without a sharp edge (windup turns): the bank angle leaves a level trim
    by more than ``bank_trigger`` with the throttle held; the input onset is where the
    1 s-average bank first moved 1 deg from its trim value."""
    phi = controls.get("phi")
    if phi is None or "da" not in tracks:
        return []
    dt = float(np.median(np.diff(t)))
    n1 = max(1, int(round(1.0 / dt)))
    ph = moving_average(fill_gaps(np.asarray(phi, dtype=np.float64))[0], n1)
    busy = np.zeros(len(t), dtype=bool)
    for e in events:
        busy[max(0, e.i_onset - n1) : e.i_end + 1] = True
    out: list[InputEvent] = []
    chk = int(round(cfg.check_time / dt))
    banked = np.abs(ph) > 5.0 * DEG
    for a, _b in runs(np.abs(ph) > cfg.bank_trigger):
        if busy[a]:
            continue
        i5 = _stretch_start(banked, busy, a)
        w0, w1 = max(0, i5 - int(round(6.0 / dt))), max(1, i5 - n1)
        ref = ph[w0:w1]
        med = float(np.median(ref))
        if busy[w0:w1].any() or abs(med) > 5.0 * DEG:
            continue  # not from a wings-level trim
        tol = max(1.0 * DEG, 2.0 * float(np.std(ref)))
        # the last sample in (w0, i5] back within tol of the trim bank, else w0
        near = np.flatnonzero(np.abs(ph[w0 + 1 : i5 + 1] - med) <= tol)
        onset = w0 + 1 + int(near[-1]) if len(near) else w0
        held = [c for c, tr in tracks.items()
                if c != "da" and _first(tr.active, onset, onset + chk) is None]  # fmt: skip
        thr = tracks.get("throttle")
        if thr is not None and ("throttle" not in held or _at_stop(thr, onset)):
            continue
        base = {c: float(np.median(tr.raw[max(0, onset - 2 * n1) : max(1, onset)]))
                for c, tr in tracks.items()}  # fmt: skip
        i_end, reason = _end(tracks, held, ("da",), [], onset, onset, len(t), dt, cfg)
        out.append(InputEvent(onset, a, i_end, (), ("da",), tuple(held), base, reason, True))
        busy[onset : i_end + 1] = True
    return out


def _stretch_start(banked: np.ndarray, busy: np.ndarray, a: int, chunk: int = 256) -> int:
    """Smallest i <= a with every sample of [i, a) banked and not busy (searched backwards in
    growing chunks)."""
    hi = a
    while hi > 0:
        lo = max(0, hi - chunk)
        off = np.flatnonzero(~banked[lo:hi] | busy[lo:hi])
        if len(off):
            return lo + int(off[-1]) + 1
        hi = lo
        chunk *= 2
    return 0


def _stop_edge(
    tracks: Mapping[str, ControlTrack], all_edges: list[Edge], i: int, gap: int
) -> int | None:
    """Index of a throttle-to-stop edge among the edges chained to edge i (gaps <= gap, within
    ``gap`` of it), when edge i is not one: a slowdown or acceleration starts there, not at
    the trim activity before it."""
    e0 = all_edges[i]
    if e0.channel == "throttle" and _to_stop(tracks["throttle"], e0):
        return None
    last = e0.i_off
    for j in range(i + 1, len(all_edges)):
        e = all_edges[j]
        if e.i_on - last > gap or e.i_on - e0.i_on > gap:
            return None
        if e.channel == "throttle" and _to_stop(tracks["throttle"], e):
            return j
        last = max(last, e.i_off)
    return None


def _reverse_stop(
    tracks: Mapping[str, ControlTrack],
    cluster: list[Edge],
    inputs: tuple[str, ...],
    i_end: int,
    reason: str,
    dt: float,
) -> Edge | None:
    """The throttle edge to the opposite stop that ended a throttle-to-stop maneuver."""
    if "throttle" not in inputs or reason != "throttle moved":
        return None
    tr = tracks["throttle"]
    first = cluster[0]
    if first.channel != "throttle":
        return None
    if not _to_stop(tr, first):
        return None
    one = int(round(1.0 / dt))
    mine = {x.i_on for x in cluster}
    for e in tr.edges_from(i_end - one):
        if e.i_on in mine:
            continue
        if e.i_on > i_end + one:
            return None
        if np.sign(e.change) != np.sign(first.change) and _to_stop(tr, e):
            return e
        return None
    return None


def _at_stop(tr: ControlTrack, i: int) -> bool:
    """Throttle at idle or full at sample i (saturated: not evidence of a held throttle)."""
    v = float(tr.smooth[min(i, len(tr.smooth) - 1)])
    return v <= 0.03 or v >= 0.97


def _joint_start(tracks: Mapping[str, ControlTrack], e: Edge, dt: float) -> bool:
    """Two or more other controls start moving within 0.5 s of edge e after 1 s at rest."""
    h = int(round(0.5 / dt))
    starting = 0
    for c, tr in tracks.items():
        if c == e.channel:
            continue
        act = tr.active
        if (
            act[max(0, e.i_on - h) : e.i_on + h].any()
            and not act[max(0, e.i_on - 3 * h) : max(0, e.i_on - h)].any()
        ):
            starting += 1
    return starting >= 2


def _settled(tr: ControlTrack, cluster: list[Edge], lo: int, lag: int, dt: float) -> int:
    """Where an input control settles after its last edge: ``lag`` later for the throttle,
    or (throttle moved to a stop) where it comes within 0.02 of the stop (at most 6 s)."""
    if tr.name != "throttle":
        return lo
    last = max((e for e in cluster if e.channel == "throttle"), key=lambda e: e.i_off)
    if not _to_stop(tr, last):
        return lo + lag
    stop = 0.0 if last.change < 0 else 1.0
    seg = np.abs(tr.smooth[lo : lo + int(round(6.0 / dt))] - stop) <= 0.01
    idx = np.flatnonzero(seg)
    return lo + max(lag, int(idx[0]) if len(idx) else lag)


def _input_snr(
    tracks: Mapping[str, ControlTrack], cluster: list[Edge], onset: int, last: int, dt: float
) -> float:
    """Largest input deviation from trim over the trim activity (std over 5 s before)."""
    g = int(round(0.2 / dt))
    lo = max(0, onset - int(round(5.0 / dt)))
    best = 0.0
    for c in dict.fromkeys(e.channel for e in cluster):
        tr = tracks[c]
        pre = tr.smooth[lo : max(lo + 1, onset - g)]
        base = float(np.median(pre))
        peak = float(np.max(np.abs(tr.smooth[onset : last + 1] - base)))
        best = max(best, peak / max(float(np.std(pre)), 0.5 * tr.hold_threshold))
    return best


def _deflected(
    tracks: Mapping[str, ControlTrack],
    cluster: list[Edge],
    onset: int,
    last: int,
    nxt: int,
    dt: float,
) -> bool:
    """A surface input (de, da, dr) is held still, away from its trim value, from the cluster's
    last edge to the next edge (a long step of a multistep or bank-to-bank input)."""
    pre = int(round(2.0 / dt))
    m = int(round(0.35 / dt))
    for c in ("de", "da", "dr"):
        own = [e for e in cluster if e.channel == c]
        if not own:
            continue
        tr = tracks[c]
        base = float(np.median(tr.raw[max(0, onset - pre) : max(1, onset)]))
        size = max(abs(e.change) for e in own)
        j = min(len(tr.smooth) - 1, last + m)
        still = not tr.active[last + m : max(last + m, nxt - m)].any()
        if still and abs(tr.smooth[j] - base) > 0.5 * size:
            return True
    return False


def _frozen(tr: ControlTrack, lo: int, hi: int) -> bool:
    """The control is still within its measurement noise over [lo, hi): the std of its
    change is at most ``FROZEN`` times what white noise of the estimated sigma gives, or
    under the control's still floor (``floors.STILL_FLOOR``: exactly constant, noise-free)."""
    seg = tr.change[max(0, lo) : max(lo + 2, hi)]
    if len(seg) == 0:  # past the record end: nothing shows the control still
        return False
    return float(np.std(seg)) <= max(FROZEN * tr.change_sigma, still_floor(tr.name))


def _keep_leading(
    on: np.ndarray,
    ch: np.ndarray,
    rel: np.ndarray,
    small: np.ndarray,
    i: int,
    j: int,
    dt: float,
) -> np.ndarray:
    """Mask of the cluster edges i..j-1 (arrays over the record's edges: i_on, channel code,
    size in edge thresholds, under LARGE_EDGE thresholds) to keep: small edges more than
    0.5 s before the first edge of the main input channel on channels with no later edge
    are left out (transients of the pilot or autopilot setting up, not the input)."""
    c_on, c_ch = on[i:j], ch[i:j]
    main = c_ch[int(np.argmax(rel[i:j]))]
    first_on = c_on[int(np.argmax(c_ch == main))]
    h = int(round(0.5 / dt))
    later = np.zeros(int(c_ch.max()) + 1, dtype=bool)
    later[c_ch[c_on >= first_on]] = True
    return ~((c_on < first_on - h) & (c_ch != main) & small[i:j] & ~later[c_ch])


def _run_start(active: np.ndarray, i: int, limit: int) -> int:
    """Start of the activity run holding sample i, at most ``limit`` samples earlier."""
    a = i
    while a > max(0, i - limit) and active[a - 1]:
        a -= 1
    return a


def _can_start(tr: ControlTrack, e: Edge, k: int, pre: int) -> bool:
    """An input starts from a steady control (no motion for ``pre`` samples before the
    edge), is large (``LARGE_EDGE`` edge thresholds), or moves the throttle to a stop."""
    if abs(e.change) >= LARGE_EDGE * tr.edge_threshold:
        return True
    act = tr.active
    a = _run_start(act, e.i_on, pre)  # a run reaching back ``pre`` samples fails anyway
    if not act[max(0, a - pre) : a].any() and e.i_on - a < pre:
        return True
    if tr.name == "throttle":
        return _to_stop(tr, e)
    return False


def _to_stop(tr: ControlTrack, e: Edge) -> bool:
    """A throttle edge that ends at idle (<= 0.03) or full (>= 0.97) within 1.5 s."""
    n15 = 3 * max(e.i_off - e.i_on, 25)
    seg = tr.smooth[e.i_peak : e.i_off + n15]
    if len(seg) == 0:
        return False
    return bool(seg.min() <= 0.03) if e.change < 0 else bool(seg.max() >= 0.97)


def _quiet_after(all_edges: list[Edge], start: int, quiet: int, first: int = 0) -> int:
    """First index >= start followed by ``quiet`` samples without an edge starting, looking
    at most ``2 quiet`` samples past start (in turbulence the trim is never free of edges;
    later recovery motion is rejected by the held-throttle rule instead). ``first``: index of
    the first edge that can end at or after start (the earlier ones are skipped)."""
    pos = start
    for j in range(first, len(all_edges)):
        e = all_edges[j]
        if e.i_off < pos:
            continue
        if e.i_on - pos >= quiet or e.i_on > start + 2 * quiet:
            break
        pos = max(pos, e.i_off)
    return pos


def _onset(tr: ControlTrack, e: Edge, dt: float) -> int:
    """Sample where the control starts to leave its previous value (before edge e): the start
    of the motion run holding the edge (at most 0.5 s earlier), plus the half-span lead of
    the centred change."""
    k = max(1, int(round(0.15 / dt)))
    a = _run_start(tr.active, e.i_on, int(round(0.5 / dt)))
    return min(a + k, e.i_peak)


def _departure(tr: ControlTrack, f: int, dt: float, n_s: int, k: int) -> int:
    """Sample where a held control starts moving, from the first 'active' sample f."""
    hi = max(1, f - k)
    held = float(np.median(tr.raw[max(0, hi - int(round(1.0 / dt))) : hi]))
    win = tr.smooth[hi : f + k + n_s + 1]
    idx = np.flatnonzero(np.abs(win - held) > 0.5 * tr.hold_threshold)
    i = hi + int(idx[0]) if len(idx) else f
    return max(0, i - n_s // 2)


def _end(
    tracks: Mapping[str, ControlTrack],
    held: list[str],
    inputs: tuple[str, ...],
    cluster: list[Edge],
    onset: int,
    last: int,
    n: int,
    dt: float,
    cfg: EventConfig,
) -> tuple[int, str]:
    """End of the maneuver: a held control leaves its value fast (by more than
    ``depart_factor`` hold thresholds within ``depart_time``), or any control shows a new edge
    after the input, whichever comes first; else ``max_duration`` or the record end."""
    n_s = max(1, int(round(cfg.smooth / dt)))
    k = max(1, int(round(cfg.span / (2 * dt))))
    settle = int(round(cfg.settle_min / dt))
    chk = int(round(cfg.check_time / dt))
    lo = last + settle
    hi = min(n, onset + int(round(cfg.max_duration / dt)))
    w = int(round(cfg.depart_time / dt))
    one = int(round(1.0 / dt))
    best: tuple[int, str] = (hi - 1, "maximum duration" if hi < n else "record end")
    for c in held:
        tr = tracks[c]
        start = lo if c in inputs else max(onset + chk, onset + settle)
        if c in inputs:
            start = _settled(tr, cluster, start, int(round(cfg.throttle_lag / dt)), dt)
        for a, _b in runs(tr.active[start:hi]):
            f = start + a
            if f >= best[0]:
                break
            ref = float(np.median(tr.raw[max(0, f - k - one) : max(1, f - k)]))
            j = min(n - 1, f + w)
            frozen = c in inputs or c == "throttle"
            if frozen or abs(tr.smooth[j] - ref) > cfg.depart_factor * tr.hold_threshold:
                i = _departure(tr, f, dt, n_s, k)
                if i < best[0]:
                    best = (max(i, start), f"{c} moved")
            break  # a slow drift: flown in closed loop, not held
    in_cluster = {id(e) for e in cluster}
    for c, tr in tracks.items():
        if c in inputs:
            continue
        for e in tr.edges_from(lo):
            if id(e) in in_cluster:
                continue
            if e.i_on >= best[0]:
                break
            ref = np.abs(tr.change[onset + one : max(onset + one + 1, e.i_on - one // 2)])
            if len(ref) > one and abs(e.change) < cfg.end_edge_factor * np.percentile(ref, 99):
                continue  # as large as the closed-loop motion during the maneuver
            i = _run_start(tr.active, e.i_on, int(round(0.5 / dt)))
            if i < best[0]:
                best = (max(i, lo), f"{c} edge")
            break
    return best
