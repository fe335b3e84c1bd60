"""Signal helpers for segmentation: gap filling, moving averages, noise level, edges.

All pure numpy on uniformly sampled arrays; times in s, values in the channel's SI unit.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Edge",
    "FilledChannels",
    "edges",
    "fill_gaps",
    "moving_average",
    "noise_sigma",
    "runs",
    "sample_interval",
    "shift_diff",
]


def sample_interval(t: np.ndarray) -> float:
    """Median sample interval [s] of a time base."""
    return float(np.median(np.diff(np.asarray(t, dtype=np.float64))))


def fill_gaps(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x with NaN linearly interpolated, mask of the samples that were NaN)."""
    x = np.asarray(x, dtype=np.float64)
    bad = ~np.isfinite(x)
    if not bad.any():
        return x, bad
    if bad.all():
        return np.zeros_like(x), bad
    i = np.arange(len(x))
    y = x.copy()
    y[bad] = np.interp(i[bad], i[~bad], x[~bad])
    return y, bad


class FilledChannels:
    """Whole channels with NaN gaps interpolated (:func:`fill_gaps`), each filled once on first
    use, so that per-maneuver code slices them instead of refilling the whole record."""

    def __init__(self, channels: Mapping[str, np.ndarray]) -> None:
        self._channels = channels
        self._cache: dict[str, tuple[np.ndarray, bool]] = {}

    def get(self, name: str) -> tuple[np.ndarray, bool] | None:
        """(filled channel, True when every sample was NaN), or None when absent."""
        hit = self._cache.get(name)
        if hit is None:
            x = self._channels.get(name)
            if x is None:
                return None
            y, bad = fill_gaps(np.asarray(x, dtype=np.float64))
            hit = self._cache[name] = (y, bool(bad.all()))
        return hit


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over n samples (shrinking window at the ends)."""
    n = max(int(n), 1)
    if n == 1 or len(x) == 0:
        return np.asarray(x, dtype=np.float64).copy()
    m = len(x)
    c = np.concatenate([[0.0], np.cumsum(x, dtype=np.float64)])
    h, a = n // 2, n - n // 2  # sample i averages [max(i - h, 0), min(i + a, m))
    k_lo, k_hi = min(h, m), max(0, min(m, m - a + 1))  # first i with i - h >= 0; i + a <= m
    upper = np.empty(m)
    upper[:k_hi] = c[a : a + k_hi]
    upper[k_hi:] = c[m]
    lower = np.empty(m)
    lower[:k_lo] = c[0]
    lower[k_lo:] = c[: m - k_lo]
    count = np.full(m, float(n))
    count[:k_lo] = np.minimum(np.arange(k_lo) + a, m)
    count[k_hi:] = m - np.maximum(np.arange(k_hi, m) - h, 0)
    return (upper - lower) / count


def noise_sigma(x: np.ndarray) -> float:
    """White-noise 1-sigma from the median absolute first difference (robust to steps)."""
    d = np.diff(np.asarray(x, dtype=np.float64))
    d = d[np.isfinite(d)]
    if len(d) == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))


def shift_diff(x: np.ndarray, k: int) -> np.ndarray:
    """x[i + k] - x[i - k] (ends padded with the edge values): a centred change over 2k."""
    k = max(int(k), 1)
    xp = np.concatenate([np.full(k, x[0]), x, np.full(k, x[-1])])
    return xp[2 * k :] - xp[: -2 * k]


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs (stop exclusive) of the True runs of a boolean mask."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return []
    d = np.diff(np.concatenate([[0], m.view(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


@dataclass(frozen=True)
class Edge:
    """A fast change of one control: channel, sample indices of the run and its peak, change."""

    channel: str
    i_on: int
    i_peak: int
    i_off: int
    change: float


def edges(channel: str, change: np.ndarray, threshold: float, *, min_gap: int = 0) -> list[Edge]:
    """Runs where |change| > threshold, one Edge per run (runs closer than min_gap merge
    only when of the same sign)."""
    out: list[Edge] = []
    for a, b in runs(np.abs(change) > threshold):
        seg = change[a:b]
        j = a + int(np.argmax(np.abs(seg)))
        e = Edge(channel, a, j, b, float(change[j]))
        if out and a - out[-1].i_off <= min_gap and np.sign(out[-1].change) == np.sign(e.change):
            p = out[-1]
            big = p if abs(p.change) >= abs(e.change) else e
            out[-1] = Edge(channel, p.i_on, big.i_peak, b, big.change)
        else:
            out.append(e)
    return out
