"""Quality rating of a maneuver (docs/domain.md §10): a score in [0, 1] and named flags.

Each flag has a stated threshold (``QualityThresholds``) and a penalty (``PENALTY``); the
score is 1 minus the sum of the penalties of the flags raised, at least 0. Rates in rad/s,
angles in rad, accelerations in m/s^2. Sensor noise is estimated from the data (median
absolute first difference), so "SNR" is relative to the measured noise, not a datasheet.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ingest.segmentation.floors import noise_floor
from ingest.segmentation.signals import (
    FilledChannels,
    fill_gaps,
    moving_average,
    noise_sigma,
    runs,
    sample_interval,
)

__all__ = ["FLAGS", "PENALTY", "QualityThresholds", "mode_frequency", "rate_quality"]

DEG = math.pi / 180.0
FLAGS = (
    "trim_not_steady",
    "amplitude_too_small",
    "amplitude_too_large",
    "spectrum_misses_mode",
    "correlated_inputs",
    "saturation",
    "dropouts",
    "turbulence",
)
PENALTY = {
    "trim_not_steady": 0.25,
    "amplitude_too_small": 0.35,
    "amplitude_too_large": 0.25,
    "spectrum_misses_mode": 0.2,
    "correlated_inputs": 0.2,
    "saturation": 0.3,
    "dropouts": 0.3,
    "turbulence": 0.2,
}
RESPONSE = {"pitch": ("q",), "roll": ("p",), "yaw": ("r",), "multi": ("p", "q", "r")}
SMALL_AMPLITUDE = ("short_period", "phugoid", "aileron_roll", "dutch_roll", "rudder_input",
                   "multisine", "thrust_input", "flap_input", "frequency_sweep")  # fmt: skip
MODE_STATES = {"short_period": ("alpha", "q"), "dutch_roll": ("beta", "r")}


@dataclass(frozen=True)
class QualityThresholds:
    """Thresholds of the flags (SI; see docs/segmentation.md)."""

    trim_min: float = 2.0  # s of trim before the input
    trim_rate: float = 0.3 * DEG  # rad/s, std of 1 s averages of p, q, r over the trim
    trim_phi_drift: float = 2.0 * DEG  # rad over the trim
    trim_v_drift: float = 1.0  # m/s over the trim
    trim_h_rate: float = 2.0  # m/s mean climb rate over the trim
    min_snr: float = 10.0  # peak rate response / rate noise sigma
    max_alpha: float = 5.0 * DEG  # excursion of alpha (or beta) from trim
    max_beta: float = 5.0 * DEG
    max_dmach: float = 0.03
    mode_power: float = 0.25  # input energy at the mode frequency / its peak
    max_correlation: float = 0.7  # |r| between two control inputs
    limit_margin: float = 0.02  # fraction of the control range counted as "at the limit"
    limit_time: float = 0.2  # s at the limit
    turb_rate: float = 0.15 * DEG  # rad/s high-passed rate RMS above the noise, at trim
    turb_accel: float = 0.15  # m/s^2 high-passed az RMS above the noise, at trim


def _seg(ch: Mapping[str, np.ndarray], name: str, i0: int, i1: int) -> np.ndarray | None:
    x = ch.get(name)
    if x is None:
        return None
    s = np.asarray(x[i0:i1], dtype=np.float64)
    return s if np.isfinite(s).sum() >= 3 else None


def _hp_rms(x: np.ndarray, n: int) -> float:
    """RMS above a 1 s moving average, with the white-noise variance removed."""
    y, _ = fill_gaps(x)
    hp = y - moving_average(y, n)
    sig = noise_sigma(y)
    return math.sqrt(max(float(np.mean(hp**2)) - sig**2, 0.0))


def _relative_power(u: np.ndarray, dt: float, w: float) -> float:
    """Input energy spectrum at w [rad/s] (mean over +-10 %) relative to its peak."""
    u = u - u[0]
    n = 1 << int(math.ceil(math.log2(max(len(u), 8) * 16)))
    spec = np.abs(np.fft.rfft(u, n)) ** 2
    om = 2 * math.pi * np.fft.rfftfreq(n, dt)
    peak = float(spec[1:].max()) if len(spec) > 1 else 0.0
    band = (om >= 0.9 * w) & (om <= 1.1 * w)
    if peak <= 0 or not band.any():
        return 0.0
    return float(spec[band].mean() / peak)


def _derivative(x: np.ndarray, dt: float, n: int) -> np.ndarray:
    """Smoothed derivative: centred difference of an n-sample moving average."""
    return np.gradient(moving_average(x, n), dt)


def mode_frequency(x1: np.ndarray, x2: np.ndarray, u: np.ndarray, dt: float) -> float | None:
    """Natural frequency [rad/s] of a second-order mode from an equation-error fit.

    x1' = a11 x1 + a12 x2 + b1 u + c1, x2' = a21 x1 + a22 x2 + b2 u + c2 by least squares
    (alpha, q, de for the short period; beta, r, dr for the Dutch roll; Klein & Morelli
    2006, ch. 5); omega_n = sqrt(det A). None when det A <= 0 or the data are too short.
    """
    n = max(3, int(round(0.2 / dt)))
    if len(x1) < 10 * n:
        return None
    xs = [fill_gaps(np.asarray(v, dtype=np.float64))[0] for v in (x1, x2, u)]
    sm = [moving_average(v, n) for v in xs]
    d1, d2 = _derivative(xs[0], dt, n), _derivative(xs[1], dt, n)
    x = np.column_stack([sm[0], sm[1], sm[2], np.ones(len(sm[0]))])[n:-n]
    a1, *_ = np.linalg.lstsq(x, d1[n:-n], rcond=None)
    a2, *_ = np.linalg.lstsq(x, d2[n:-n], rcond=None)
    det = a1[0] * a2[1] - a1[1] * a2[0]
    return math.sqrt(det) if det > 0 else None


def rate_quality(
    t: np.ndarray,
    ch: Mapping[str, np.ndarray],
    *,
    mtype: str,
    axis: str,
    inputs: Sequence[str],
    baseline: Mapping[str, float],
    i_trim: tuple[int, int],
    i_input: tuple[int, int],
    i_man: tuple[int, int],
    limits: Mapping[str, tuple[float, float]] | None = None,
    thresholds: QualityThresholds | None = None,
    dt: float | None = None,
    filled: FilledChannels | None = None,
) -> tuple[float, tuple[str, ...], dict[str, float]]:
    """(score, flags, figures) of one maneuver; index pairs are [start, stop) samples.

    ``dt``: the record's median sample interval [s] and ``filled``: its gap-filled channels,
    when the caller has them (computed here otherwise). Only the samples of the maneuver and
    its trim are read."""
    th = thresholds or QualityThresholds()
    dt = sample_interval(t) if dt is None else dt
    filled = FilledChannels(ch) if filled is None else filled
    n1 = max(1, int(round(1.0 / dt)))
    t0, t1 = i_trim
    m0, m1 = i_man
    u0, u1 = i_input
    fig: dict[str, float] = {"trim_duration": float((t1 - t0) * dt)}
    flags: list[str] = []
    # --- trim steadiness
    steady = (t1 - t0) * dt >= th.trim_min
    if steady:
        for r in ("p", "q", "r"):
            x = _seg(ch, r, t0, t1)
            if x is not None:
                s = float(np.std(moving_average(fill_gaps(x)[0], n1)))
                fig[f"trim_std_{r}"] = s
                steady &= s <= th.trim_rate
        for name, lim in (("phi", th.trim_phi_drift), ("vtas", th.trim_v_drift)):
            x = _seg(ch, name, t0, t1)
            if x is not None:
                xs = moving_average(fill_gaps(x)[0], n1)
                fig[f"trim_drift_{name}"] = float(np.ptp(xs))
                steady &= float(np.ptp(xs)) <= lim
        h = _seg(ch, "h", t0, t1)
        if h is not None:
            hs = fill_gaps(h)[0]
            rate = float(np.polyfit(np.arange(len(hs)) * dt, hs, 1)[0])
            fig["trim_h_rate"] = rate
            steady &= abs(rate) <= th.trim_h_rate
    if not steady:
        flags.append("trim_not_steady")
    # --- amplitude
    if mtype in SMALL_AMPLITUDE or mtype in ("bank_to_bank",):
        snr = 0.0
        for r in RESPONSE.get(axis, ()):
            hit = filled.get(r)
            if hit is None:
                continue
            y = hit[0]
            ref = float(np.median(y[t0:t1])) if t1 > t0 else float(y[m0])
            peak = float(np.max(np.abs(moving_average(y[m0:m1], 5) - ref)))
            sig = max(noise_sigma(y[m0:m1]), noise_floor(r))
            snr = max(snr, peak / sig)
        if RESPONSE.get(axis):
            fig["snr"] = snr
            if snr < th.min_snr:
                flags.append("amplitude_too_small")
    if mtype in SMALL_AMPLITUDE:
        big = False
        for name, lim in (("alpha", th.max_alpha), ("beta", th.max_beta)):
            hit = filled.get(name) if ch.get(name) is not None else filled.get(f"{name}_vane")
            if hit is None:
                continue
            y = hit[0]
            ref = float(np.median(y[t0:t1])) if t1 > t0 else float(y[m0])
            exc = float(np.max(np.abs(moving_average(y[m0:m1], 5) - ref)))
            fig[f"d{name}"] = exc
            big |= exc > lim
        hit = filled.get("mach")
        if hit is not None and mtype != "phugoid":
            y = hit[0]
            ref = float(np.median(y[t0:t1])) if t1 > t0 else float(y[m0])
            dm = float(np.max(np.abs(moving_average(y[m0:m1], n1) - ref)))
            fig["dmach"] = dm
            big |= dm > th.max_dmach
        if big:
            flags.append("amplitude_too_large")
    # --- spectrum against the mode identified from the response
    pair = MODE_STATES.get(mtype)
    main = inputs[0] if inputs else None
    if pair is not None and main is not None and ch.get(pair[1]) is not None:
        x1 = ch.get(pair[0]) if ch.get(pair[0]) is not None else ch.get(pair[0] + "_vane")
        if x1 is not None:
            w = mode_frequency(x1[m0:m1], ch[pair[1]][m0:m1], ch[main][m0:m1], dt)
            if w is not None:
                u = fill_gaps(np.asarray(ch[main][u0:u1], dtype=np.float64))[0]
                u = np.concatenate([[baseline[main]], u, [baseline[main]]]) - baseline[main]
                rel = _relative_power(u, dt, w)
                fig.update(mode_frequency=w, mode_power=rel)
                if rel < th.mode_power:
                    flags.append("spectrum_misses_mode")
    # --- correlated inputs
    moving = [c for c in inputs if c in ("de", "da", "dr", "throttle")]
    if len(moving) >= 2:
        worst = 0.0
        for a in range(len(moving)):
            for b in range(a + 1, len(moving)):
                xa = fill_gaps(np.asarray(ch[moving[a]][m0:m1], dtype=np.float64))[0]
                xb = fill_gaps(np.asarray(ch[moving[b]][m0:m1], dtype=np.float64))[0]
                if np.std(xa) > 0 and np.std(xb) > 0:
                    worst = max(worst, abs(float(np.corrcoef(xa, xb)[0, 1])))
        fig["max_input_correlation"] = worst
        if worst > th.max_correlation:
            flags.append("correlated_inputs")
    # --- saturation at known limits
    need = int(round(th.limit_time / dt))
    for name, (lo, hi) in (limits or {}).items():
        if name == "throttle" and mtype in ("slowdown", "level_accel_decel"):
            continue
        x = ch.get(name)
        if x is None:
            continue
        y = moving_average(fill_gaps(np.asarray(x[m0:m1], dtype=np.float64))[0], 5)
        tol = th.limit_margin * (hi - lo)
        at = (y <= lo + tol) | (y >= hi - tol)
        if any(b - a >= need for a, b in runs(at)):
            flags.append("saturation")
            fig["saturated_channel"] = float("nan")
            break
    # --- dropouts: NaN samples or time gaps inside the maneuver
    tt = np.asarray(t[m0:m1], dtype=np.float64)
    gaps = int(np.sum(np.diff(tt) > 1.5 * dt)) if len(tt) > 1 else 0
    nan = 0
    for name, x in ch.items():
        seg = np.asarray(x[m0:m1], dtype=np.float64)
        if name in ("fuel_mass",):
            continue
        nan = max(nan, int(np.sum(~np.isfinite(seg))))
    fig.update(time_gaps=float(gaps), nan_samples=float(nan))
    if gaps or nan:
        flags.append("dropouts")
    # --- turbulence at trim
    if t1 - t0 >= n1:
        turb = False
        for name in ("p", "q", "r"):
            x = _seg(ch, name, t0, t1)
            if x is not None:
                v = _hp_rms(x, n1)
                fig[f"turb_{name}"] = v
                turb |= v > th.turb_rate
        x = _seg(ch, "az", t0, t1)
        if x is not None:
            v = _hp_rms(x, n1)
            fig["turb_az"] = v
            turb |= v > th.turb_accel
        if turb:
            flags.append("turbulence")
    score = max(0.0, 1.0 - sum(PENALTY[f] for f in flags))
    return score, tuple(flags), fig
