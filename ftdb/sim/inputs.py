"""Pure input-signal generators: each returns samples on a given time vector [s].

Shapes follow Klein & Morelli, *Aircraft System Identification* (AIAA 2006), ch. 9, and
docs/domain.md section 9. Every signal is zero before its start time ``t0`` and (except step and
ramp) after its end. Amplitudes are in the unit of the axis (rad for surfaces, fraction for
throttle). Levels switch at the sample where ``t >= edge - 1e-9`` (right-continuous steps,
with a nanosecond tolerance so that edges on the sample grid are not lost to rounding).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

_EPS = 1e-9


def _t(t: ArrayLike) -> np.ndarray:
    return np.asarray(t, dtype=float)


def step(t: ArrayLike, *, t0: float = 0.0, amplitude: float = 1.0) -> np.ndarray:
    """Step of height ``amplitude`` at t0."""
    t = _t(t)
    return np.where(t >= t0 - _EPS, amplitude, 0.0)


def pulse(t: ArrayLike, *, t0: float = 0.0, width: float = 1.0, amplitude: float = 1.0):
    """Rectangular pulse: ``amplitude`` on [t0, t0 + width)."""
    t = _t(t)
    return np.where((t >= t0 - _EPS) & (t < t0 + width - _EPS), amplitude, 0.0)


def multistep(
    t: ArrayLike,
    *,
    t0: float = 0.0,
    dt: float = 1.0,
    amplitude: float = 1.0,
    pattern: Sequence[float] = (3, 2, 1, 1),
    signs: Sequence[float] | None = None,
) -> np.ndarray:
    """Multistep: level i lasts pattern[i] * dt [s] with sign signs[i] (default +, -, +, -).

    The default pattern is the 3211 (+A 3dt, -A 2dt, +A dt, -A dt).
    """
    t = _t(t)
    if signs is None:
        signs = [1.0 if i % 2 == 0 else -1.0 for i in range(len(pattern))]
    if len(signs) != len(pattern):
        raise ValueError("signs and pattern differ in length")
    out = np.zeros_like(t)
    start = t0
    for width, sign in zip(pattern, signs, strict=True):
        end = start + width * dt
        out = np.where((t >= start - _EPS) & (t < end - _EPS), sign * amplitude, out)
        start = end
    return out


def doublet(t: ArrayLike, *, t0: float = 0.0, dt: float = 1.0, amplitude: float = 1.0):
    """Doublet: +A for dt [s], then -A for dt."""
    return multistep(t, t0=t0, dt=dt, amplitude=amplitude, pattern=(1, 1))


def ramp(t: ArrayLike, *, t0: float = 0.0, duration: float = 1.0, amplitude: float = 1.0):
    """Linear ramp from 0 at t0 to ``amplitude`` at t0 + duration, held afterwards."""
    t = _t(t)
    return amplitude * np.clip((t - t0) / duration, 0.0, 1.0)


def _taper(tau: np.ndarray, duration: float, fade: float) -> np.ndarray:
    """Raised-cosine fade in and out over ``fade`` seconds (1 in between)."""
    if fade <= 0.0:
        return np.ones_like(tau)
    w = np.ones_like(tau)
    a = tau < fade
    w[a] = 0.5 * (1.0 - np.cos(np.pi * tau[a] / fade))
    b = tau > duration - fade
    w[b] = 0.5 * (1.0 - np.cos(np.pi * (duration - tau[b]) / fade))
    return w


def sweep(
    t: ArrayLike,
    *,
    t0: float = 0.0,
    duration: float = 20.0,
    f0: float = 0.1,
    f1: float = 2.0,
    amplitude: float = 1.0,
    kind: str = "linear",
    fade: float = 0.0,
) -> np.ndarray:
    """Frequency sweep A sin(phase) from f0 to f1 [Hz] over ``duration`` [s].

    kind "linear": f(tau) = f0 + (f1 - f0) tau / T; "exponential": f(tau) = f0 (f1/f0)^(tau/T).
    ``fade`` [s]: raised-cosine fade in/out at each end.
    """
    t = _t(t)
    tau = t - t0
    inside = (tau >= 0.0) & (tau <= duration)
    tt = np.clip(tau, 0.0, duration)
    if kind == "linear":
        phase = 2.0 * np.pi * (f0 * tt + 0.5 * (f1 - f0) * tt**2 / duration)
    elif kind == "exponential":
        ratio = f1 / f0
        phase = 2.0 * np.pi * f0 * duration / math.log(ratio) * (ratio ** (tt / duration) - 1.0)
    else:
        raise ValueError(f"unknown sweep kind {kind!r}")
    return np.where(inside, amplitude * np.sin(phase) * _taper(tt, duration, fade), 0.0)


def schroeder_phases(n: int, power: Sequence[float] | None = None) -> np.ndarray:
    """Schroeder phases [rad] for n harmonics with relative powers (default equal).

    phi_k = phi_1 - 2 pi sum_{j<k} (k - j) P_j, phi_1 = 0, P normalised to sum 1
    (Klein & Morelli 2006, sec. 9.4).
    """
    p = np.ones(n) if power is None else np.asarray(power, dtype=float)
    p = p / p.sum()
    phases = np.zeros(n)
    for k in range(1, n):
        j = np.arange(k)
        phases[k] = -2.0 * np.pi * np.sum((k - j) * p[j])
    return phases


def multisine(
    t: ArrayLike,
    *,
    t0: float = 0.0,
    period: float = 10.0,
    harmonics: Sequence[int] = (1, 2, 3, 4, 5),
    amplitude: float = 1.0,
    power: Sequence[float] | None = None,
    phases: Sequence[float] | None = None,
    duration: float | None = None,
    zero_start: bool = True,
) -> np.ndarray:
    """Sum of sines at harmonics k/period [Hz], scaled to peak |u| = ``amplitude``.

    Component amplitudes are sqrt(power_k); phases default to Schroeder phases. With
    ``zero_start`` the whole signal is shifted in time (equal time shift on every
    component) to its first upward zero crossing, so it starts and, for whole periods,
    ends at zero. Zero outside [t0, t0 + duration] (duration defaults to one period).
    """
    t = _t(t)
    k = np.asarray(harmonics, dtype=float)
    p = np.ones(len(k)) if power is None else np.asarray(power, dtype=float)
    ph = schroeder_phases(len(k), p) if phases is None else np.asarray(phases, dtype=float)
    amp = np.sqrt(p / p.sum())
    w = 2.0 * np.pi * k / period

    def raw(tau: np.ndarray) -> np.ndarray:
        return np.sin(np.multiply.outer(tau, w) + ph) @ amp

    grid = np.linspace(0.0, period, 4096, endpoint=False)
    ug = raw(grid)
    shift = 0.0
    if zero_start:
        up = np.nonzero((ug[:-1] <= 0.0) & (ug[1:] > 0.0))[0]
        if len(up):
            i = up[0]
            if ug[i] == 0.0:
                shift = grid[i]
            else:
                from scipy.optimize import brentq

                shift = brentq(lambda x: float(raw(np.array([x]))[0]), grid[i], grid[i + 1],
                               xtol=1e-15)  # fmt: skip
    peak = np.abs(raw(grid + shift)).max()
    dur = period if duration is None else duration
    tau = t - t0
    inside = (tau >= 0.0) & (tau <= dur)
    return np.where(inside, amplitude / peak * raw(np.clip(tau, 0.0, dur) + shift), 0.0)


def multisine_axes(
    t: ArrayLike,
    *,
    t0: float = 0.0,
    period: float = 10.0,
    harmonics: Sequence[int],
    n_axes: int,
    amplitudes: Sequence[float],
    duration: float | None = None,
) -> list[np.ndarray]:
    """Mutually orthogonal multisines: axis j gets harmonics[j::n_axes] (interleaved)."""
    if len(amplitudes) != n_axes:
        raise ValueError("one amplitude per axis")
    return [
        multisine(
            t,
            t0=t0,
            period=period,
            harmonics=list(harmonics)[j::n_axes],
            amplitude=amplitudes[j],
            duration=duration,
        )  # fmt: skip
        for j in range(n_axes)
    ]


def bank_to_bank(
    t: ArrayLike,
    *,
    t0: float = 0.0,
    amplitude: float = 1.0,
    roll_time: float = 2.0,
    hold_time: float = 3.0,
) -> np.ndarray:
    """Open-loop bank-to-bank aileron input.

    +A for roll_time (roll into a bank), 0 for hold_time, -A for 2 roll_time (roll through to
    the opposite bank), 0 for hold_time, +A for roll_time (back to wings level), then 0.
    """
    return multistep(
        t, t0=t0, dt=1.0, amplitude=amplitude,
        pattern=(roll_time, hold_time, 2 * roll_time, hold_time, roll_time),
        signs=(1.0, 0.0, -1.0, 0.0, 1.0),
    )  # fmt: skip


def relative_peak_factor(u: ArrayLike) -> float:
    """RPF = (max - min) / (2 sqrt(2) rms); 1 for a single sine."""
    u = np.asarray(u, dtype=float)
    return float((u.max() - u.min()) / (2.0 * math.sqrt(2.0) * math.sqrt(np.mean(u**2))))


def bank_to_bank_duration(roll_time: float, hold_time: float) -> float:
    """Total length [s] of a bank_to_bank input."""
    return 4.0 * roll_time + 2.0 * hold_time


def multistep_duration(dt: float, pattern: Sequence[float] = (3, 2, 1, 1)) -> float:
    """Total length [s] of a multistep input."""
    return float(sum(pattern)) * dt
