"""Smoothed numerical differentiation (docs/domain.md section 5): local polynomial fits.

Savitzky-Golay filtering = a least-squares polynomial fitted in a sliding window and
differentiated analytically (Klein & Morelli 2006, section 11.4, "smoothed numerical
differentiation"). Raw finite differences amplify noise by 1/dt and are never used.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.estimation.errors import EstimationError


def savgol_filter(
    y: np.ndarray, window: int, polyorder: int, *, deriv: int = 0, delta: float = 1.0
) -> np.ndarray:
    """``scipy.signal.savgol_filter(y, window, polyorder, deriv, delta, mode="interp")`` of a
    1-D ``y`` in numpy (scipy.signal costs about 1.5 s CPU to import): the least-squares
    polynomial of each centred window, differentiated ``deriv`` times at its centre; the first
    and last ``window // 2`` samples from the polynomials of the first and last windows."""
    half = window // 2
    xc = np.arange(window, dtype=float) - half  # positions in a window about its centre
    fit = np.linalg.pinv(np.vander(xc, polyorder + 1, increasing=True))  # (p+1, window)

    def weights(at: np.ndarray) -> np.ndarray:  # (len(at), window): derivative at ``at``
        d = np.zeros((at.size, polyorder + 1))
        for k in range(deriv, polyorder + 1):
            d[:, k] = math.perm(k, deriv) * at ** (k - deriv)
        return d @ fit / delta**deriv

    out = np.empty(y.size)
    out[half : y.size - half] = (
        np.lib.stride_tricks.sliding_window_view(y, window) @ weights(np.zeros(1))[0]
    )
    out[:half] = weights(xc[:half]) @ y[:window]
    out[y.size - half :] = weights(xc[half + 1 :]) @ y[y.size - window :]
    return out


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
    return savgol_filter(y, w, polyorder, deriv=1, delta=dt)


def smooth(y: np.ndarray, dt: float, *, window_s: float = 0.2, polyorder: int = 3) -> np.ndarray:
    """Local-polynomial smoothed ``y`` (same window rule as ``smooth_derivative``)."""
    y = np.asarray(y, dtype=float)
    w = _window(dt, window_s, polyorder, y.size)
    return savgol_filter(y, w, polyorder)
