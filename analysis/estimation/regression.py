"""Ordinary least squares with standard errors corrected for coloured residuals.

z = X theta + v, theta = (X'X)^-1 X'z, s^2 = v'v/(N - p) (Klein & Morelli 2006, ch. 5).
Flight-data residuals are coloured, which makes s^2 (X'X)^-1 optimistic. The corrected
covariance (Klein & Morelli 2006, section 5.x) is

    Cov(theta) = (X'X)^-1 [ sum_i sum_j x(i) Rvv(i - j) x(j)' ] (X'X)^-1

within each maneuver, Rvv from an autoregressive model of the residuals at all lags,
corrected for the fit (``analysis.estimation.colored``; ``max_lag=L`` instead gives Morelli's
banded sum of the sample autocovariance over |i - j| <= L).

Fixed terms moved to the measured side (z - Xc c, c a prediction with 1-sigma sigma_c) are
given as ``consider``: their uncertainty adds S Pc S', S = -(X'X)^-1 X'Xc, to the reported
covariance, the plain and the corrected one alike (``analysis.estimation.consider``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from analysis.estimation.colored import auto_max_lag, corrected_covariance
from analysis.estimation.consider import Consider, from_regression
from analysis.estimation.errors import EstimationError

__all__ = [
    "FixedTerm",
    "RegressionResult",
    "auto_max_lag",
    "block_correlation",
    "colored_covariance",
    "least_squares",
]


@dataclass(frozen=True)
class FixedTerm:
    """A fixed regressor on the measured side of a fit: its column, the value whose
    contribution (value x column) the caller subtracted from z, and that value's 1-sigma."""

    column: np.ndarray
    value: float
    sigma: float


@dataclass(frozen=True)
class RegressionResult:
    """Least-squares fit: estimates, standard errors (coloured-corrected and white), fit
    statistics. Units follow the regressors; ``s2`` is the residual variance [unit(z)^2].

    With fixed terms considered (``consider``), ``covariance``, ``std_errors`` and
    ``std_errors_white`` include their S Pc S'; ``covariance_noise`` and
    ``std_errors_noise`` are the reported ones without it; ``covariance_white`` is always
    s^2 (X'X)^-1 (noise only)."""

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
    covariance_noise: np.ndarray | None = None
    std_errors_noise: np.ndarray | None = None
    consider: Consider | None = None

    def as_dict(self) -> dict[str, float]:
        """Estimates by name."""
        return dict(zip(self.names, self.estimates.tolist(), strict=True))

    def std_dict(self) -> dict[str, float]:
        """Standard errors by name (coloured-residual corrected when requested)."""
        return dict(zip(self.names, self.std_errors.tolist(), strict=True))

    def std_dict_plain(self) -> dict[str, float]:
        """Plain (white-residual) standard errors s (X'X)^-1/2 by name (with the consider
        terms' share, when any)."""
        return dict(zip(self.names, self.std_errors_white.tolist(), strict=True))

    def std_dict_noise_only(self) -> dict[str, float]:
        """The reported standard errors without the consider terms' share, by name."""
        sd = self.std_errors if self.std_errors_noise is None else self.std_errors_noise
        return dict(zip(self.names, sd.tolist(), strict=True))

    def correlation(self) -> np.ndarray:
        """Correlation matrix of the estimates: the data's (noise-only covariance; the
        consider terms move the estimates together but say nothing of identifiability)."""
        cov = self.covariance if self.covariance_noise is None else self.covariance_noise
        d = np.sqrt(np.diag(cov))
        return cov / np.outer(d, d)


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
    consider: Mapping[str, FixedTerm] | None = None,
) -> RegressionResult:
    """Least-squares fit of ``z`` on named ``regressors`` (or a matrix ``x`` with ``names``).

    ``segments`` are the lengths of independent pieces (maneuvers) of the data, for the
    coloured-residual correction; ``max_lag`` None: the autoregressive correction
    (``RegressionResult.max_lag`` is then its order), an int: Morelli's banded sum.
    ``consider``: fixed terms already subtracted from ``z`` whose 1-sigma goes into the
    standard errors (those with sigma 0 are left out). Raises EstimationError when the
    regressors are linearly dependent (naming them).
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
    cons, xc = _consider(x, names, consider)
    # the noise from the residuals of the fit with the consider terms freed: a fixed value's
    # error (dc xc) is no noise, and outside the regressors' span it would inflate s^2
    v_n, s2_n = (v, s2) if cons is None else _wide_residuals(x, xc, z)
    cov_white = s2_n * xtx_inv
    if colored:
        cov, lag = colored_covariance(x, v_n, xtx_inv, segments or [n], max_lag)
    else:
        cov, lag = cov_white, 0
    added = cons.added if cons is not None else np.zeros_like(cov)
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
        std_errors=np.sqrt(np.abs(np.diag(cov + added))),
        std_errors_white=np.sqrt(np.diag(cov_white + added)),
        covariance=cov + added,
        r_squared=float(r2),
        f_statistic=float(f),
        s2=s2,
        n=n,
        residuals=v,
        fitted=fitted,
        max_lag=lag,
        colored=colored,
        covariance_white=cov_white,
        covariance_noise=cov if cons is not None else None,
        std_errors_noise=np.sqrt(np.abs(np.diag(cov))) if cons is not None else None,
        consider=cons,
    )


def _wide_residuals(x: np.ndarray, xc: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, float]:
    """Residuals and residual variance of ``z`` fitted on the regressors ``x`` and the fixed
    terms' columns ``xc`` together (normalised columns, rank-revealing least squares)."""
    a = np.column_stack([x, xc])
    norms = np.linalg.norm(a, axis=0)
    a = a / np.where(norms == 0, 1.0, norms)
    coef, _, rank, _ = np.linalg.lstsq(a, z, rcond=1e-10)
    v = z - a @ coef
    if z.size <= rank:
        raise EstimationError(
            f"least_squares: {z.size} samples for {rank} regressors and fixed terms"
        )
    return v, float(v @ v / (z.size - rank))


def _consider(
    x: np.ndarray, names: tuple[str, ...], consider: Mapping[str, FixedTerm] | None
) -> tuple[Consider | None, np.ndarray]:
    """The consider terms of a fit on ``x`` and their columns (None and no columns when no
    term has a positive sigma)."""
    n = x.shape[0]
    both = sorted(set(names) & set(consider or {}))
    if both:
        raise EstimationError(f"least_squares: {both} cannot be both fitted and fixed")
    bad = [k for k, t in (consider or {}).items() if not (np.isfinite(t.sigma) and t.sigma >= 0)]
    if bad:
        raise EstimationError(f"least_squares: consider term(s) {bad} need a finite sigma >= 0")
    terms = {k: t for k, t in (consider or {}).items() if t.sigma > 0}
    if not terms:
        return None, np.zeros((n, 0))
    xc = np.column_stack(
        [np.broadcast_to(np.asarray(t.column, float), (n,)) for t in terms.values()]
    )
    if not np.all(np.isfinite(xc)):
        raise EstimationError(f"least_squares: consider column(s) of {list(terms)} hold NaN or inf")
    cons = from_regression(x, xc, {k: t.value for k, t in terms.items()},
                           {k: float(t.sigma) for k, t in terms.items()})  # fmt: skip
    return cons, xc
