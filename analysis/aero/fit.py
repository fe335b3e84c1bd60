"""Flight-only table fit of one coefficient on a rectangular grid (alpha, Mach, ...).

Each node's value is a local linear fit of the estimates in the cells around it: estimate i
(value y_i, standard error s_i, condition x_i) has the weight c_ij = B_ij / s_i^2, B_ij its
multilinear (hat) weight on node j, and

    y_i ~ theta_j + g_j . (x_i - x_j)      (weighted least squares, weights c_ij)

gives theta_j; the slope terms enter only along axes where those estimates spread (else the
fit is the bound-weighted mean), so a linear trend is tabulated without bias at the edges.
The internal SE of theta_j is the sandwich bound of that fit from the s_i; the external SE
scales it by the square root of the fit's reduced chi-square; the node's SE is the larger.
An estimate whose normalised residual |y_i - f(x_i)| / sqrt(s_i^2 + SE_f(x_i)^2) against the
interpolated table f exceeds the limit (default 3) is flagged an outlier and left out (the
worst first, then refit, until none is left). Nodes no estimate reaches have NaN value and SE
(no flight data).

Repeats: estimates at the same condition (within a quarter of the breakpoint spacing on every
axis) must agree within their bounds. Their scatter about each group's bound-weighted mean,
chi2 = sum (y_i - ybar_g)^2 / s_i^2 on sum (n_g - 1) degrees of freedom, gives the Birge ratio
R = sqrt(chi2 / dof); when R > 1 every bound is scaled by R and the table refitted (the same
estimates used), so the table's SE covers the between-run scatter the runs' own bounds miss.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: Normalised residual above which an estimate is an outlier.
OUTLIER_LIMIT = 3.0
#: Estimates closer than this fraction of the breakpoint spacing on every axis are repeats.
REPEAT_TOLERANCE = 0.25


@dataclass(frozen=True)
class Grid:
    """Table axes: names (estimate-frame columns, SI) and increasing breakpoints per axis."""

    axes: tuple[str, ...]
    breakpoints: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        if len(self.axes) != len(self.breakpoints) or not self.axes:
            raise ValueError("a grid needs one breakpoint list per axis")
        for name, bp in zip(self.axes, self.breakpoints, strict=True):
            b = np.asarray(bp, float)
            if b.size < 2 or np.any(np.diff(b) <= 0) or not np.all(np.isfinite(b)):
                raise ValueError(f"axis {name}: breakpoints must be 2+ increasing finite values")

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of breakpoints per axis."""
        return tuple(len(b) for b in self.breakpoints)

    def weights(self, coords: np.ndarray) -> np.ndarray:
        """Multilinear interpolation weights (n points x n nodes, C order) of points
        ``coords`` (n x n axes); coordinates outside the grid are clamped to its edge."""
        x = np.atleast_2d(np.asarray(coords, float))
        n = x.shape[0]
        out = np.zeros((n, int(np.prod(self.shape))))
        idx, frac = [], []
        for d, bp in enumerate(self.breakpoints):
            b = np.asarray(bp, float)
            xd = np.clip(x[:, d], b[0], b[-1])
            i = np.clip(np.searchsorted(b, xd, side="right") - 1, 0, len(b) - 2)
            idx.append(i)
            frac.append((xd - b[i]) / (b[i + 1] - b[i]))
        for corner in np.ndindex(*(2,) * len(self.axes)):
            w = np.ones(n)
            flat = np.zeros(n, dtype=int)
            for d, c in enumerate(corner):
                w = w * (frac[d] if c else 1.0 - frac[d])
                flat = flat * self.shape[d] + idx[d] + c
            np.add.at(out, (np.arange(n), flat), w)
        return out

    def interpolate(self, table: np.ndarray, coords: np.ndarray) -> np.ndarray:
        """Table values (shape ``self.shape``) interpolated at points (n x n axes)."""
        return self.weights(coords) @ np.asarray(table, float).ravel()

    def to_dict(self) -> dict[str, list[float]]:
        """Axis name -> breakpoints (JSON-ready)."""
        return {a: [float(v) for v in b] for a, b in zip(self.axes, self.breakpoints, strict=True)}

    @classmethod
    def from_dict(cls, axes: Mapping[str, Sequence[float]]) -> Grid:
        """The inverse of :meth:`to_dict`."""
        return cls(tuple(axes), tuple(tuple(float(v) for v in b) for b in axes.values()))


#: Default breakpoint spacing per axis (SI: alpha rad, altitude m, qbar Pa).
DEFAULT_STEP = {"alpha": math.radians(2.0), "mach": 0.05, "altitude": 1000.0, "qbar": 2000.0}


def default_breakpoints(values: np.ndarray, step: float) -> tuple[float, ...]:
    """Breakpoints every ``step`` covering the data with one empty node beyond each end."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise ValueError("no finite flight condition to place the breakpoints")
    lo = math.floor(v.min() / step - 1e-9) - 1
    hi = math.ceil(v.max() / step + 1e-9) + 1
    return tuple(round(k * step, 12) for k in range(lo, hi + 1))


@dataclass(frozen=True)
class TableFit:
    """Flight-only fit of one coefficient: node values and SEs (NaN where no estimate
    reaches), per-node estimate count and effective count, per-estimate fitted value,
    normalised residual and outlier flag (``used`` False for outliers)."""

    value: np.ndarray
    std_error: np.ndarray
    std_error_internal: np.ndarray
    n_points: np.ndarray
    n_eff: np.ndarray
    fitted: np.ndarray
    residual: np.ndarray
    outlier: np.ndarray
    repeats: Scatter | None = None


@dataclass(frozen=True)
class Scatter:
    """Scatter of repeated estimates: groups of 2+, chi2 about their means, its degrees of
    freedom, the Birge ratio sqrt(chi2/dof) (NaN without repeats), the chance of a chi2 this
    large from bounds that hold, and the factor applied to every bound (max(1, ratio))."""

    groups: int
    chi2: float
    dof: int
    ratio: float
    p_value: float
    scale: float

    def to_dict(self) -> dict[str, float | int | None]:
        """JSON-ready (NaN as None)."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in self.__dict__.items()}  # fmt: skip


def condition_groups(grid: Grid, coords: np.ndarray) -> np.ndarray:
    """A label per point: points linked by steps within REPEAT_TOLERANCE of the breakpoint
    spacing on every axis share one (one flight condition)."""
    x = np.atleast_2d(np.asarray(coords, float))
    tol = REPEAT_TOLERANCE * np.array([np.mean(np.diff(bp)) for bp in grid.breakpoints])
    group = np.arange(len(x))
    for i in range(len(x)):  # single linkage
        near = np.flatnonzero(np.all(np.abs(x - x[i]) <= tol, axis=1))
        group[np.isin(group, group[near])] = group[i]
    return group


def repeat_scatter(grid: Grid, coords: np.ndarray, values: np.ndarray,
                   std_errors: np.ndarray) -> Scatter:  # fmt: skip
    """Scatter of the repeats among the estimates (module docstring, "Repeats")."""
    from scipy.stats import chi2 as chi2_dist

    y, s = np.asarray(values, float), np.asarray(std_errors, float)
    group = condition_groups(grid, coords)
    chi2, dof, n_groups = 0.0, 0, 0
    for g in np.unique(group):
        sel = group == g
        if sel.sum() < 2:
            continue
        w = 1.0 / s[sel] ** 2
        mean = (w * y[sel]).sum() / w.sum()
        chi2 += float((w * (y[sel] - mean) ** 2).sum())
        dof += int(sel.sum()) - 1
        n_groups += 1
    if dof == 0:
        return Scatter(0, 0.0, 0, math.nan, math.nan, 1.0)
    ratio = math.sqrt(chi2 / dof)
    return Scatter(n_groups, chi2, dof, ratio, float(chi2_dist.sf(chi2, dof)), max(1.0, ratio))


def _nodes(grid: Grid, x: np.ndarray, b: np.ndarray, y: np.ndarray, s: np.ndarray,
           use: np.ndarray):  # fmt: skip
    m = b.shape[1]
    theta, internal, external = np.full(m, np.nan), np.full(m, np.nan), np.full(m, np.nan)
    count, n_eff = np.zeros(m, int), np.zeros(m)
    nodes = np.array(list(np.ndindex(*grid.shape)))
    steps = [np.mean(np.diff(bp)) for bp in grid.breakpoints]
    for j in range(m):
        sel = use & (b[:, j] > 0)
        if not sel.any():
            continue
        c = b[sel, j] / s[sel] ** 2
        xj = np.array([grid.breakpoints[d][nodes[j, d]] for d in range(len(grid.axes))])
        dx = (x[sel] - xj) / steps
        cols = [np.ones(sel.sum())]
        for d in range(dx.shape[1]):
            if np.ptp(dx[:, d]) > 1e-6 and len(np.unique(dx[:, d].round(6))) >= 2:
                cols.append(dx[:, d])
        X = np.column_stack(cols)
        while X.shape[1] > 1 and X.shape[0] <= X.shape[1]:
            X = X[:, :-1]
        xtc = X.T * c
        info = xtc @ X
        if np.linalg.cond(info) > 1e12:
            X, xtc = X[:, :1], (X[:, :1]).T * c
            info = xtc @ X
        inv = np.linalg.inv(info)
        beta = inv @ (xtc @ y[sel])
        cov = inv @ ((xtc * s[sel] ** 2) @ xtc.T) @ inv
        res = y[sel] - X @ beta
        ne = c.sum() ** 2 / (c**2).sum()
        dof = ne - X.shape[1]
        chi2 = (c * res**2).sum() / c.sum() * ne / dof if dof > 1e-9 else 0.0
        theta[j] = beta[0]
        internal[j] = math.sqrt(max(cov[0, 0], 0.0))
        # the weighted mean square residual against the mean square bound: > 1 when the
        # estimates disagree beyond their bounds
        ms_bound = (c * s[sel] ** 2).sum() / c.sum()
        external[j] = internal[j] * math.sqrt(chi2 / ms_bound) if ms_bound > 0 else 0.0
        count[j], n_eff[j] = int(sel.sum()), ne
    se = np.where(np.isfinite(theta), np.fmax(internal, external), np.nan)
    return theta, se, internal, count, n_eff


def fit_table(
    grid: Grid,
    coords: np.ndarray,
    values: np.ndarray,
    std_errors: np.ndarray,
    *,
    outlier_limit: float = OUTLIER_LIMIT,
) -> TableFit:
    """Fit one coefficient's flight table (module docstring); ``coords`` n x n axes (SI),
    ``values`` and ``std_errors`` (> 0, finite) of the n estimates."""
    x = np.atleast_2d(np.asarray(coords, float))
    y = np.asarray(values, float)
    s = np.asarray(std_errors, float)
    if not (len(x) == len(y) == len(s)):
        raise ValueError("coords, values and std_errors need one row per estimate")
    if np.any(~np.isfinite(s) | (s <= 0)) or np.any(~np.isfinite(y)) or np.any(~np.isfinite(x)):
        raise ValueError("every estimate needs a finite value, condition and positive bound")
    b = grid.weights(x)
    use = np.ones(len(y), bool)
    for _ in range(len(y) + 1):
        theta, se, internal, count, n_eff = _nodes(grid, x, b, y, s, use)
        fitted = b @ np.nan_to_num(theta)
        resid = (y - fitted) / np.sqrt(s**2 + (b @ np.nan_to_num(se)) ** 2)
        new = use & (np.abs(resid) > outlier_limit)
        # leave out the worst new outlier only (one bad estimate can drag its neighbours)
        if not new.any() or use.sum() <= 1:
            break
        worst = int(np.argmax(np.where(new, np.abs(resid), -1.0)))
        use[worst] = False
    repeats = repeat_scatter(grid, x[use], y[use], s[use])
    if repeats.scale > 1.0:  # repeats disagree beyond their bounds: widen every bound
        s = s * repeats.scale
        theta, se, internal, count, n_eff = _nodes(grid, x, b, y, s, use)
        fitted = b @ np.nan_to_num(theta)
        resid = (y - fitted) / np.sqrt(s**2 + (b @ np.nan_to_num(se)) ** 2)
    shape = grid.shape
    return TableFit(
        value=theta.reshape(shape), std_error=se.reshape(shape),
        std_error_internal=internal.reshape(shape), n_points=count.reshape(shape),
        n_eff=n_eff.reshape(shape), fitted=fitted, residual=resid, outlier=~use,
        repeats=repeats,
    )  # fmt: skip
