"""Smoothed numerical differentiation (docs/domain.md section 5): local polynomial fits.

Savitzky-Golay filtering = a least-squares polynomial fitted in a sliding window and
differentiated analytically (Klein & Morelli 2006, section 11.4, "smoothed numerical
differentiation"). Raw finite differences amplify noise by 1/dt and are never used.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from analysis.estimation.errors import EstimationError


def _window(dt: float, window_s: float, polyorder: int, n: int) -> int:
    w = int(round(window_s / dt))
    w = max(w, polyorder + 2)
    if w % 2 == 0:
        w += 1
    if w > n:
        raise EstimationError(f"smoothing window of {w} samples is longer than the data ({n})")
    return w


def smooth_derivative(
    y: np.ndarray, dt: float, *, window_s: float = 0.2, polyorder: int = 3
) -> np.ndarray:
    """Time derivative of ``y`` [unit/s] from a local polynomial of ``polyorder`` over
    ``window_s`` seconds (sample interval ``dt`` [s]); ends use the polynomial fitted to the
    first/last window."""
    y = np.asarray(y, dtype=float)
    w = _window(dt, window_s, polyorder, y.size)
    return savgol_filter(y, w, polyorder, deriv=1, delta=dt, mode="interp")


def smooth(y: np.ndarray, dt: float, *, window_s: float = 0.2, polyorder: int = 3) -> np.ndarray:
    """Local-polynomial smoothed ``y`` (same window rule as ``smooth_derivative``)."""
    y = np.asarray(y, dtype=float)
    w = _window(dt, window_s, polyorder, y.size)
    return savgol_filter(y, w, polyorder, deriv=0, mode="interp")
