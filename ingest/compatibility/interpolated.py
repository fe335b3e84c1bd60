"""Output channels linearly interpolated from a slower rate, reduced to their own samples.

A slower channel (10-Hz GNSS velocities in a 50-Hz window) that was linearly interpolated onto
the fast time base is a straight line between its samples: its second differences vanish
(to rounding) except at the original samples. Output error would count every interpolated
value as an independent measurement, about ``step`` times the information the channel holds,
with its noise variance underestimated (2/3 of it for a ratio of 5), and the standard errors
of what the channel determines come out too small. Such a channel is kept at its own samples
only (NaN elsewhere, which the fit skips).

Detected: kinks (nonzero second differences) at 80 % or more of the points of one sample grid
``i = r (mod step)``, ``step`` >= 2, none elsewhere, and at least three of them (a
piecewise-linear noise-free signal with a few corners is left alone). Samples of the slower
channel that do not fall on the fast time base (a non-integer rate ratio or an offset clock)
are not detected.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["interpolation_step", "keep_own_samples"]

# |second difference| at or below this fraction of the signal's scale counts as a straight
# line (float64 linear interpolation leaves ~1e-15).
_STRAIGHT = 1e-9


def interpolation_step(t: np.ndarray, x: np.ndarray) -> tuple[int, int] | None:
    """(step, offset) when the finite samples of x are a linear interpolation between every
    step-th sample, starting at index ``offset`` of the finite samples; else None."""
    ok = np.isfinite(x)
    if not ok.all():
        idx = np.flatnonzero(ok)
        if len(idx) == 0 or idx[-1] - idx[0] + 1 != len(idx):
            return None  # gaps inside: already at its own samples (or irregular)
        t, x = t[ok], x[ok]
    n = len(x)
    if n < 8:
        return None
    d = np.diff(t)
    if np.max(np.abs(d - d.mean())) > 1e-6 * d.mean():
        return None
    d2 = x[2:] - 2.0 * x[1:-1] + x[:-2]
    scale = float(np.max(np.abs(x)) + np.max(np.abs(np.diff(x))))
    kinks = np.flatnonzero(np.abs(d2) > _STRAIGHT * scale) + 1  # sample index of each kink
    if len(kinks) < 3:
        return None
    step = int(np.min(np.diff(kinks)))
    if step < 2:
        return None
    offset = int(kinks[0] % step)
    grid = len(range(offset if offset >= 1 else step, n - 1, step))  # grid points 1 .. n-2
    if np.any(kinks % step != offset) or len(kinks) < 0.8 * grid:
        return None  # off the grid, or a few corners of a piecewise-linear signal
    return step, offset


def keep_own_samples(
    t: np.ndarray, outputs: Mapping[str, np.ndarray], sources: Mapping[str, str]
) -> tuple[dict[str, np.ndarray], list[str]]:
    """The outputs with every interpolated channel set to NaN between its own samples, and a
    note per channel so reduced (named by its source channel)."""
    out = dict(outputs)
    by_step: dict[int, list[str]] = {}
    for name, x in outputs.items():
        found = interpolation_step(t, x)
        if found is None:
            continue
        step, offset = found
        first = int(np.argmax(np.isfinite(x)))
        keep = np.zeros(len(x), bool)
        keep[first + offset :: step] = True
        out[name] = np.where(keep & np.isfinite(x), x, np.nan)
        by_step.setdefault(step, []).append(sources.get(name, name))
    notes = [
        f"{' '.join(names)} linearly interpolated between samples {step} apart: fitted at "
        "those samples only"
        for step, names in by_step.items()
    ]
    return out, notes
