"""White-noise level of a sampled signal, estimated from the signal itself.

The k-th differences of white noise of standard deviation sigma have variance
C(2k, k) sigma^2 (2 for first, 6 for second differences); a smooth signal adds little to them
at flight-test sample rates. The spread is taken robustly (median absolute deviation), so the
few samples where an input steps or bends do not count as noise, and noise-free data give 0.
Used to tell a channel that moves from one that only carries noise.
"""

from __future__ import annotations

from math import comb, sqrt

import numpy as np

__all__ = ["noise_std"]

#: Median absolute deviation -> standard deviation of a normal distribution.
MAD_TO_STD = 1.482602218505602


def noise_std(x: np.ndarray, order: int = 2) -> float:
    """Robust white-noise standard deviation of ``x`` (NaN samples dropped) from its
    ``order``-th differences; NaN with fewer than ``order + 3`` finite samples."""
    v = np.asarray(x, float)
    v = v[np.isfinite(v)]
    if v.size < order + 3:
        return float("nan")
    d = np.diff(v, order)
    mad = float(np.median(np.abs(d - np.median(d))))
    return MAD_TO_STD * mad / sqrt(comb(2 * order, order))
