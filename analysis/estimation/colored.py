"""Standard errors corrected for coloured residuals (Morelli's method, as SIDPAC's ``r_colores``).

The Cramer-Rao bound M^-1 assumes white residuals. Flight-data residuals are coloured
(turbulence, model error), which makes it optimistic. With S_i = dy(i)/dtheta the output
sensitivities at sample i, R the weighting (measurement-noise) covariance and Rvv(k) the
residual autocovariance (Klein & Morelli 2006, sections 5.x and 6.x):

    Cov(theta) = M^-1 [ sum_i sum_j S_i' R^-1 Rvv(i - j) R^-1 S_j ] M^-1,
    Rvv(k) = 1/N sum_i v(i) v(i + k)'   (ny x ny, all output pairs),

the double sum taken within each maneuver over lags |i - j| <= L (a banded sum: one matrix
product per lag). Equation error is the one-output case with S = X and R = s^2.
With white residuals Rvv(k) ~ 0 for k != 0 and Rvv(0) ~ R, so the corrected covariance
equals M^-1 up to the sampling noise of Rvv.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

MIN_LAG = 5  # smallest lag window of the correction
BAND = 1.96  # 95 % white-noise band of a normalised autocorrelation: +-BAND/sqrt(N)


def autocovariance(v: np.ndarray, max_lag: int) -> np.ndarray:
    """Rvv(k) = 1/N sum_i v(i) v(i + k)' for k = 0 .. max_lag: (max_lag + 1, ny, ny) for
    residuals ``v`` (N, ny) or (N,) (then (max_lag + 1, 1, 1)); cross-correlations by FFT."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    n = v.shape[0]
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(v, nfft, axis=0)
    # r[k, a, b] = sum_i v_a(i) v_b(i + k): conj(F_a) F_b
    r = np.fft.irfft(np.conj(f)[:, :, None] * f[:, None, :], nfft, axis=0)
    return r[: max_lag + 1] / n


def auto_max_lag(v: np.ndarray) -> int:
    """Lag window L: three times the first lag at which the residual autocorrelation of every
    output drops inside its 95 % white-noise band +-1.96/sqrt(N), at least ``MIN_LAG``, at most
    N/4."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    n = v.shape[0]
    r = autocovariance(v - v.mean(axis=0), n // 4)
    diag = np.einsum("kaa->ka", r)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.abs(diag[1:] / diag[0])
    firsts = []
    for a in range(v.shape[1]):
        inside = np.nonzero(~(rho[:, a] >= BAND / np.sqrt(n)))[0]
        firsts.append(int(inside[0]) + 1 if inside.size else n // 4)
    return int(min(max(3 * max(firsts), MIN_LAG), n // 4))


def lag_sum(sw: np.ndarray, rvv: np.ndarray, *, taper: bool = False) -> np.ndarray:
    """sum_i sum_j sw_i' Rvv(i - j) sw_j over |i - j| <= L for weighted sensitivities ``sw``
    (N, ny, p) (= R^-1 S) and autocovariances ``rvv`` (L + 1, ny, ny); returns (p, p).
    ``taper`` weights lag k by 1 - k/(L + 1) (Bartlett), which makes the sum positive
    semidefinite."""
    n, _, p = sw.shape
    lags = min(rvv.shape[0], n)
    flat = sw.reshape(-1, p)
    mid = flat.T @ np.einsum("ab,kbq->kaq", rvv[0], sw).reshape(-1, p)
    for k in range(1, lags):
        a = sw[:-k].reshape(-1, p).T @ np.einsum("ab,kbq->kaq", rvv[k], sw[k:]).reshape(-1, p)
        mid += (1.0 - k / lags if taper else 1.0) * (a + a.T)
    return 0.5 * (mid + mid.T)


def _psd(a: np.ndarray) -> bool:
    w = np.linalg.eigvalsh(a)
    return bool(w[0] >= -1e-10 * max(w[-1], 0.0))


def corrected_covariance(
    m_inv: np.ndarray,
    sens: Sequence[np.ndarray],
    res: Sequence[np.ndarray],
    cols: Sequence[Sequence[int]],
    w: np.ndarray,
    max_lag: int | None = None,
) -> tuple[np.ndarray, int]:
    """Morelli's coloured-residual covariance of all unknowns and the largest lag window used.

    Per maneuver: sensitivities ``sens`` (N, ny, p_local) of its unknowns ``cols`` (indices
    into the full vector), residuals ``res`` (N, ny); ``w`` = R^-1; ``m_inv`` the inverse
    information matrix of all unknowns. ``max_lag`` None: ``auto_max_lag`` per maneuver.
    A maneuver whose plain (Morelli) lag sum is not positive semidefinite (a truncated window
    over residuals with negative autocorrelation, e.g. of differentiated rates) uses the
    Bartlett-tapered sum instead, so no variance comes out negative.
    """
    n_all = m_inv.shape[0]
    mid = np.zeros((n_all, n_all))
    lags = [0]
    for s, v, c in zip(sens, res, cols, strict=True):
        lag = auto_max_lag(v) if max_lag is None else int(min(max_lag, v.shape[0] - 1))
        lags.append(lag)
        sw = np.einsum("yz,kzp->kyp", w, s)
        rvv = autocovariance(v, lag)
        part = lag_sum(sw, rvv)
        if not _psd(part):
            part = lag_sum(sw, rvv, taper=True)
        mid[np.ix_(c, c)] += part
    return m_inv @ mid @ m_inv, max(lags)


def std_from(cov: np.ndarray) -> np.ndarray:
    """Square roots of a covariance diagonal (negative round-off clipped to 0)."""
    return np.sqrt(np.clip(np.diag(cov), 0.0, None))
