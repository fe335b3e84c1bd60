"""Flight-only table fit of one coefficient on a rectangular grid (alpha, Mach, ...).

Each estimate y_i with standard error s_i at condition x_i spreads onto the grid nodes of its
cell with the multilinear (hat) weights B_ij, so a node's value is the bound-weighted mean of
the estimates around it, c_ij = B_ij / s_i^2:

    theta_j = sum_i c_ij y_i / sum_i c_ij,   internal SE_j^2 = sum_i c_ij^2 s_i^2 / (sum_i c_ij)^2

and its external SE is the weighted scatter of those estimates about theta_j divided by the
effective number of estimates, n_eff = (sum c)^2 / sum c^2; the node's SE is the larger of
the two, so estimates that disagree beyond their bounds widen the table's bound. An estimate
whose normalised residual |y_i - f(x_i)| / s_i against the interpolated table exceeds the limit
(default 3) is flagged an outlier and left out; the fit is repeated until no new outlier
appears. Nodes no estimate reaches have NaN value and SE (no flight data).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: Normalised residual above which an estimate is an outlier.
OUTLIER_LIMIT = 3.0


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


def _nodes(b: np.ndarray, y: np.ndarray, s: np.ndarray, use: np.ndarray):
    c = b * (use / s**2)[:, None]
    sc = c.sum(axis=0)
    sc2 = (c**2).sum(axis=0)
    has = sc > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        theta = np.where(has, (c * y[:, None]).sum(axis=0) / sc, np.nan)
        internal = np.where(has, np.sqrt((c**2 * (s**2)[:, None]).sum(axis=0)) / sc, np.nan)
        n_eff = np.where(has, sc**2 / np.where(sc2 > 0, sc2, 1.0), 0.0)
        dev2 = (c * (y[:, None] - np.nan_to_num(theta)[None, :]) ** 2).sum(axis=0)
        scatter = np.where(n_eff > 1.0 + 1e-9, dev2 / sc * n_eff / (n_eff - 1.0), 0.0)
        external = np.sqrt(scatter / np.where(n_eff > 0, n_eff, 1.0))
    se = np.where(has, np.maximum(internal, external), np.nan)
    count = ((b > 0) & use[:, None]).sum(axis=0)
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
        theta, se, internal, count, n_eff = _nodes(b, y, s, use)
        fitted = b @ np.nan_to_num(theta)
        resid = (y - fitted) / s
        new = use & (np.abs(resid) > outlier_limit)
        # leave out the worst new outlier only (one bad estimate can drag its neighbours)
        if not new.any() or use.sum() <= 1:
            break
        worst = int(np.argmax(np.where(new, np.abs(resid), -1.0)))
        use[worst] = False
    shape = grid.shape
    return TableFit(
        value=theta.reshape(shape), std_error=se.reshape(shape),
        std_error_internal=internal.reshape(shape), n_points=count.reshape(shape),
        n_eff=n_eff.reshape(shape), fitted=fitted, residual=resid, outlier=~use,
    )  # fmt: skip
