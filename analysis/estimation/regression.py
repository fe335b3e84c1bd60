"""Ordinary least squares with standard errors corrected for coloured residuals.

z = X theta + v, theta = (X'X)^-1 X'z, s^2 = v'v/(N - p) (Klein & Morelli 2006, ch. 5).
Flight-data residuals are coloured, which makes s^2 (X'X)^-1 optimistic. The corrected
covariance is Morelli's (Klein & Morelli 2006, section 5.x, eq. for Cov(theta) with residual
autocorrelation):

    Cov(theta) = (X'X)^-1 [ sum_i sum_j x(i) Rvv(i - j) x(j)' ] (X'X)^-1,
    Rvv(k) = 1/N sum_i v(i) v(i + k),

the double sum taken over lags |i - j| <= L within each maneuver.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from analysis.estimation.colored import auto_max_lag, corrected_covariance
from analysis.estimation.errors import EstimationError

__all__ = [
    "RegressionResult",
    "auto_max_lag",
    "block_correlation",
    "colored_covariance",
    "least_squares",
]


@dataclass(frozen=True)
class RegressionResult:
    """Least-squares fit: estimates, standard errors (coloured-corrected and white), fit
    statistics. Units follow the regressors; ``s2`` is the residual variance [unit(z)^2]."""

    names: tuple[str, ...]
    estimates: np.ndarray
    std_errors: np.ndarray
    std_errors_white: np.ndarray
    covariance: np.ndarray
    r_squared: float
    f_statistic: float
    s2: float
    n: int
    residuals: np.ndarray
    fitted: np.ndarray
    max_lag: int
    colored: bool
    covariance_white: np.ndarray | None = None

    def as_dict(self) -> dict[str, float]:
        """Estimates by name."""
        return dict(zip(self.names, self.estimates.tolist(), strict=True))

    def std_dict(self) -> dict[str, float]:
        """Standard errors by name (coloured-residual corrected when requested)."""
        return dict(zip(self.names, self.std_errors.tolist(), strict=True))

    def std_dict_plain(self) -> dict[str, float]:
        """Plain (white-residual) standard errors s (X'X)^-1/2 by name."""
        return dict(zip(self.names, self.std_errors_white.tolist(), strict=True))

    def correlation(self) -> np.ndarray:
        """Correlation matrix of the estimates."""
        d = np.sqrt(np.diag(self.covariance))
        return self.covariance / np.outer(d, d)


def block_correlation(regs: Mapping[str, RegressionResult]) -> tuple[list[str], np.ndarray]:
    """Parameter names and the block-diagonal correlation matrix of independently fitted
    equations (``regs``: fit per equation)."""
    names = [n for r in regs.values() for n in r.names]
    m = np.zeros((len(names), len(names)))
    k = 0
    for r in regs.values():
        p = len(r.names)
        m[k : k + p, k : k + p] = r.correlation()
        k += p
    return names, m


def colored_covariance(
    x: np.ndarray, v: np.ndarray, xtx_inv: np.ndarray, segments: Sequence[int], max_lag: int | None
) -> tuple[np.ndarray, int]:
    """Morelli's coloured-residual covariance, summed within segments (maneuver lengths): the
    one-output case of ``analysis.estimation.colored.corrected_covariance`` (S = X, R = 1,
    M^-1 = (X'X)^-1)."""
    bounds = np.cumsum([0, *segments])
    sens = [x[a:b, None, :] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    res = [v[a:b, None] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    cols = [range(x.shape[1])] * len(sens)
    return corrected_covariance(xtx_inv, sens, res, cols, np.ones((1, 1)), max_lag)


def least_squares(
    z: np.ndarray,
    regressors: Mapping[str, np.ndarray] | None = None,
    *,
    x: np.ndarray | None = None,
    names: Sequence[str] | None = None,
    colored: bool = True,
    max_lag: int | None = None,
    segments: Sequence[int] | None = None,
) -> RegressionResult:
    """Least-squares fit of ``z`` on named ``regressors`` (or a matrix ``x`` with ``names``).

    ``segments`` are the lengths of independent pieces (maneuvers) of the data, for the
    coloured-residual correction; ``max_lag`` None chooses it with ``auto_max_lag``.
    Raises EstimationError when the regressors are linearly dependent (naming them).
    """
    z = np.asarray(z, dtype=float).ravel()
    if regressors is not None:
        names = tuple(regressors)
        x = np.column_stack(
            [np.broadcast_to(np.asarray(regressors[k], float), z.shape) for k in names]
        )
    elif x is None or names is None:
        raise EstimationError("least_squares needs regressors or x and names")
    names = tuple(names)
    x = np.asarray(x, dtype=float)
    n, p = x.shape
    if z.size != n:
        raise EstimationError(f"least_squares: z has {z.size} samples, regressors {n}")
    if n <= p:
        raise EstimationError(f"least_squares: {n} samples for {p} parameters")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
        raise EstimationError("least_squares: regressors or measured data contain NaN or inf")
    norms = np.linalg.norm(x, axis=0)
    dead = [nm for nm, s in zip(names, norms, strict=True) if s == 0.0]
    if dead:
        raise EstimationError(
            f"regressor(s) {dead} are identically zero: parameters unidentifiable"
        )
    xn = x / norms
    sv = np.linalg.svd(xn, compute_uv=False)
    if sv[-1] < 1e-10 * sv[0]:
        _, _, vt = np.linalg.svd(xn, full_matrices=False)
        culprits = [nm for nm, w in zip(names, vt[-1], strict=True) if abs(w) > 0.2]
        raise EstimationError(
            f"regressors {culprits} are linearly dependent (condition number "
            f"{sv[0] / sv[-1]:.3g}): their parameters cannot be separated by these data"
        )
    xtx_inv = np.linalg.inv(x.T @ x)
    theta = xtx_inv @ (x.T @ z)
    fitted = x @ theta
    v = z - fitted
    s2 = float(v @ v / (n - p))
    cov_white = s2 * xtx_inv
    if colored:
        cov, lag = colored_covariance(x, v, xtx_inv, segments or [n], max_lag)
    else:
        cov, lag = cov_white, 0
    zbar = z.mean()
    sst = float(np.sum((z - zbar) ** 2))
    sse = float(v @ v)
    r2 = 1.0 - sse / sst if sst > 0 else 0.0
    has_const = bool(np.any(np.ptp(x, axis=0) == 0))
    dof_model = p - 1 if has_const else p
    ssr = sst - sse if has_const else float(fitted @ fitted)
    f = (ssr / max(dof_model, 1)) / s2 if s2 > 0 else np.inf
    return RegressionResult(
        names=names,
        estimates=theta,
        std_errors=np.sqrt(np.abs(np.diag(cov))),
        std_errors_white=np.sqrt(np.diag(cov_white)),
        covariance=cov,
        r_squared=float(r2),
        f_statistic=float(f),
        s2=s2,
        n=n,
        residuals=v,
        fitted=fitted,
        max_lag=lag,
        colored=colored,
        covariance_white=cov_white,
    )
