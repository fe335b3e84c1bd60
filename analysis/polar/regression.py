"""Ordinary least squares with standard errors corrected for coloured residuals.

The white-noise covariance s^2 (X'X)^-1 is optimistic when the residuals are autocorrelated,
as flight-data residuals are. The corrected covariance (Klein & Morelli 2006, section 5.2.2;
Morelli & Klein, J. Aircraft 34(2), 1997) is

    cov = D [ sum_i sum_j x_i R_vv(i - j) x_j' ] D,   D = (X'X)^-1,

evaluated within each independent segment (maneuver), with R_vv the autocovariance of an
autoregressive model of the residuals at all lags (Yule-Walker, order by AIC), corrected for
the fit's own removal of residual power: ``analysis.estimation.colored`` (method ``"ar"``),
whose docstring states the method, its references and its Monte Carlo figures. Not the raw
sample autocorrelation: summed over all lags that is exactly zero for a constant regressor
(least-squares residuals sum to zero), which would make the intercept CD0 look perfectly
known. ``colored_sandwich`` (the middle term alone, for other estimators' sensitivities) uses
the same autoregressive model without the fit correction (it has no D).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.estimation.colored import (
    MAX_AR_ORDER,
    corrected_covariance,
    toeplitz_sum,
    var_autocovariance,
    var_fit,
)

__all__ = ["LsqResult", "colored_sandwich", "least_squares", "residual_autocovariance"]


@dataclass(frozen=True, eq=False)
class LsqResult:
    """Least-squares estimate: parameters, corrected and white covariances, residuals, fit."""

    theta: np.ndarray
    cov: np.ndarray  # corrected for coloured residuals
    cov_white: np.ndarray  # s^2 (X'X)^-1
    residuals: np.ndarray
    s2: float
    r2: float
    n: int

    @property
    def se(self) -> np.ndarray:
        """Standard errors corrected for coloured residuals."""
        return np.sqrt(np.diag(self.cov))

    @property
    def se_white(self) -> np.ndarray:
        """Standard errors assuming white residuals."""
        return np.sqrt(np.diag(self.cov_white))


def residual_autocovariance(v: np.ndarray, max_order: int = MAX_AR_ORDER) -> np.ndarray:
    """Autocovariance of v for lags 0..n-1 from a Yule-Walker AR(p) fit, p by AIC
    (``analysis.estimation.colored.var_fit``), extended by the model's own recursion (zero
    once it has decayed to 1e-13)."""
    v = np.asarray(v, dtype=float)
    n = v.size
    coef, r0 = var_fit(v, max_order)
    acov = np.zeros(n)
    model = var_autocovariance(coef, r0, n)[:, 0, 0]
    acov[: model.size] = model
    return acov


def colored_sandwich(
    x: np.ndarray, v: np.ndarray, segments: np.ndarray | None = None
) -> np.ndarray:
    """sum_i sum_j x_i R_vv(i - j) x_j' summed over segments (x: n x p, v: residuals n)."""
    if segments is None:
        segments = np.zeros(v.size, dtype=int)
    p = x.shape[1]
    middle = np.zeros((p, p))
    for seg in np.unique(segments):
        idx = segments == seg
        xs, vs = x[idx], v[idx]
        if vs.size < 2:
            middle += np.outer(xs[0], xs[0]) * vs[0] ** 2 if vs.size else 0.0
            continue
        middle += toeplitz_sum(xs[:, None, :], residual_autocovariance(vs)[:, None, None])
    return middle


def least_squares(x: np.ndarray, z: np.ndarray, *, segments: np.ndarray | None = None) -> LsqResult:
    """Fit z = X theta by least squares; covariance corrected for coloured residuals.

    ``segments`` labels independent stretches (e.g. maneuvers); residual autocorrelation is
    estimated within each and lags never cross a boundary.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    n, p = x.shape
    if n <= p:
        raise ValueError(f"least squares needs more samples ({n}) than parameters ({p})")
    theta, *_ = np.linalg.lstsq(x, z, rcond=None)
    v = z - x @ theta
    s2 = float(v @ v / (n - p))
    d = np.linalg.inv(x.T @ x)
    cov_white = s2 * d
    labels = np.zeros(n, dtype=int) if segments is None else np.asarray(segments)
    parts = [labels == seg for seg in np.unique(labels)]
    cov, _ = corrected_covariance(d, [x[i][:, None, :] for i in parts],
                                  [v[i][:, None] for i in parts], [range(p)] * len(parts),
                                  np.ones((1, 1)))  # fmt: skip
    # The corrected covariance is never smaller than the white one in practice; guard the
    # degenerate case where the sample autocorrelation underestimates it.
    if np.any(np.diag(cov) < np.diag(cov_white)):
        scale = np.max(np.diag(cov_white) / np.maximum(np.diag(cov), 1e-300))
        cov = cov * max(1.0, scale)
    zc = z - z.mean()
    r2 = float(1.0 - (v @ v) / (zc @ zc)) if zc @ zc > 0 else float("nan")
    return LsqResult(theta=theta, cov=cov, cov_white=cov_white, residuals=v, s2=s2, r2=r2, n=n)
