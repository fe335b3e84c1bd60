"""The aerodynamic database: one fused table per coefficient, built from flight estimates and
the prediction, evaluated at a flight condition, stored as JSON.

Coefficients are the terms of ``ftdb.sim.aircraft.AERO_TERMS`` (nondimensional, per rad,
rates by b/2V and cbar/2V, ftdb's canonical control signs); the derivatives are tabulated on
the main grid (alpha and Mach by default), the drag polar (CD0, k of CD = CD0 + k CL^2) on
the Mach axis alone. A coefficient no accepted estimate reaches is the prediction everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from analysis.aero.fit import OUTLIER_LIMIT, Grid, fit_table
from analysis.aero.fusion import PRIOR_FLOOR, PRIOR_FRACTION, fuse, prior_std_error
from ftdb.sim.aircraft import AERO_TERMS

#: Coefficients of the drag polar, tabulated against Mach only.
POLAR_TERMS = ("CD0", "k")
#: Aircraft-file ``[predicted.polar]`` key of each polar term.
POLAR_KEYS = {"CD0": "cd0", "k": "k"}
#: A repeat scatter less likely than this from bounds that hold is warned.
REPEAT_P = 0.05


def _float(v: Any) -> float:
    return math.nan if v is None else float(v)


@dataclass(frozen=True)
class Coefficient:
    """One coefficient's tables on its grid: fused value and SE, prior and its SE, the
    flight-only fit (NaN where no data), estimates per node and the flight share."""

    name: str
    grid: Grid
    value: np.ndarray
    std_error: np.ndarray
    prior: float
    prior_se: float
    prior_source: str
    flight: np.ndarray
    flight_se: np.ndarray
    n_points: np.ndarray
    flight_weight: np.ndarray

    def at(self, **condition: float) -> float:
        """Value interpolated at a condition (axis name -> SI value; clamped to the grid)."""
        x = np.array([[float(condition[a]) for a in self.grid.axes]])
        return float(self.grid.interpolate(self.value, x)[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN as None)."""

        def arr(a: np.ndarray) -> Any:
            return [None if not np.isfinite(v) else float(v) for v in np.asarray(a, float).ravel()]

        return {
            "axes": self.grid.to_dict(), "value": arr(self.value),
            "std_error": arr(self.std_error), "prior": self.prior,
            "prior_se": self.prior_se if math.isfinite(self.prior_se) else None,
            "prior_source": self.prior_source, "flight": arr(self.flight),
            "flight_se": arr(self.flight_se), "n_points": [int(v) for v in self.n_points.ravel()],
            "flight_weight": arr(self.flight_weight),
        }  # fmt: skip

    @classmethod
    def from_dict(cls, name: str, d: Mapping[str, Any]) -> Coefficient:
        """The inverse of :meth:`to_dict`."""
        grid = Grid.from_dict(d["axes"])

        def arr(key: str) -> np.ndarray:
            vals = [np.nan if v is None else float(v) for v in d[key]]
            return np.asarray(vals, float).reshape(grid.shape)

        return cls(
            name=name, grid=grid, value=arr("value"), std_error=arr("std_error"),
            prior=float(d["prior"]), prior_se=_float(d.get("prior_se")),
            prior_source=str(d.get("prior_source", "")), flight=arr("flight"),
            flight_se=arr("flight_se"),
            n_points=np.asarray(d["n_points"], int).reshape(grid.shape),
            flight_weight=arr("flight_weight"),
        )  # fmt: skip


@dataclass(frozen=True)
class AeroTables:
    """A whole database: coefficients by name, the flight estimates used (one dict each,
    with residual and outlier flag), the update rule's settings and warnings."""

    coefficients: dict[str, Coefficient]
    points: list[dict[str, Any]] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def grid(self) -> Grid:
        """The main grid (of the derivatives)."""
        return next(c.grid for n, c in self.coefficients.items() if n not in POLAR_TERMS)

    def at(self, **condition: float) -> dict[str, float]:
        """Every coefficient at a condition (axis name -> SI value)."""
        return {n: c.at(**condition) for n, c in self.coefficients.items()}

    def tables_dict(self) -> dict[str, Any]:
        """Coefficient name -> :meth:`Coefficient.to_dict`."""
        return {n: c.to_dict() for n, c in self.coefficients.items()}

    @classmethod
    def from_stored(
        cls,
        tables: Mapping[str, Any],
        points: list[dict[str, Any]] | None = None,
        settings: Mapping[str, Any] | None = None,
        warnings: tuple[str, ...] = (),
    ) -> AeroTables:
        """A database from its stored JSON parts."""
        coeffs = {n: Coefficient.from_dict(n, d) for n, d in tables.items()}
        return cls(coeffs, list(points or []), dict(settings or {}), tuple(warnings))


def predicted_terms(predicted: Mapping[str, Any]) -> dict[str, float]:
    """The aircraft file's ``[predicted]`` as AERO_TERMS values (polar from
    ``[predicted.polar]``); terms it lacks are left out (see :func:`build_tables`)."""
    polar = predicted.get("polar") or {}
    out: dict[str, float] = {}
    for name in AERO_TERMS:
        src = polar.get(POLAR_KEYS[name]) if name in POLAR_TERMS else predicted.get(name)
        if isinstance(src, int | float) and np.isfinite(src):
            out[name] = float(src)
    return out


def build_tables(
    estimates: pd.DataFrame,
    predicted: Mapping[str, float],
    grid: Grid,
    polar_grid: Grid,
    *,
    uncertainty: Mapping[str, float] | None = None,
    fraction: float = PRIOR_FRACTION,
    floor: float = PRIOR_FLOOR,
    outlier_limit: float = OUTLIER_LIMIT,
) -> AeroTables:
    """Fit and fuse every coefficient of AERO_TERMS.

    ``predicted``: the prediction per term (:func:`predicted_terms`); a term it lacks is
    the flight fit alone where estimates reach and 0 elsewhere (``prior_source`` ``"none"``,
    NaN SE), with a warning. ``estimates`` has one row per accepted estimate: ``parameter``,
    ``estimate``, ``std_error``, the grid's axis columns and ``run_id``/``estimate_id``;
    derivative rows go on ``grid``, polar rows (CD0, k) on ``polar_grid``; rows of other
    parameters are ignored, rows without a finite condition on the axes left out (warned).
    """
    coeffs: dict[str, Coefficient] = {}
    points: list[dict[str, Any]] = []
    warnings: list[str] = []
    diagnostics: dict[str, dict[str, Any]] = {}
    for name in AERO_TERMS:
        g = polar_grid if name in POLAR_TERMS else grid
        has_prior = name in predicted
        prior = float(predicted.get(name, 0.0))
        psd, src = prior_std_error(name, prior, uncertainty, fraction=fraction, floor=floor)
        rows = estimates[estimates["parameter"] == name] if len(estimates) else estimates
        if len(rows):
            finite = np.isfinite(rows[list(g.axes)].to_numpy(float)).all(axis=1)
            if not finite.all():
                warnings.append(f"{name}: {int((~finite).sum())} estimate(s) without a "
                                f"{'/'.join(g.axes)} condition left out")  # fmt: skip
                rows = rows[finite]
        shape = g.shape
        flight = np.full(shape, np.nan)
        flight_se = np.full(shape, np.nan)
        count = np.zeros(shape, int)
        if len(rows):
            x = rows[list(g.axes)].to_numpy(float)
            y, s = rows["estimate"].to_numpy(float), rows["std_error"].to_numpy(float)
            fit = fit_table(g, x, y, s, outlier_limit=outlier_limit)
            flight, flight_se, count = fit.value, fit.std_error, fit.n_points
            for k, (_, r) in enumerate(rows.iterrows()):
                points.append({
                    "parameter": name, "run_id": int(r["run_id"]),
                    "estimate_id": int(r["estimate_id"]), "estimate": float(r["estimate"]),
                    "std_error": float(r["std_error"]),
                    **{a: float(r[a]) for a in g.axes},
                    "fitted": float(fit.fitted[k]), "residual": float(fit.residual[k]),
                    "outlier": bool(fit.outlier[k]),
                })  # fmt: skip
            if fit.repeats is not None and fit.repeats.dof > 0:
                rep = fit.repeats
                diagnostics[name] = {"repeats": rep.to_dict()}
                if rep.p_value < REPEAT_P:
                    warnings.append(
                        f"{name}: repeated estimates scatter {rep.ratio:.2g} times their "
                        f"standard errors (chi2 {rep.chi2:.3g} on {rep.dof} dof, p "
                        f"{rep.p_value:.2g}); every bound scaled by {rep.scale:.2g}"
                    )
            if fit.outlier.any():
                n_out = int(fit.outlier.sum())
                warnings.append(
                    f"{name}: {n_out} of {len(rows)} estimate(s) left out as outliers "
                    f"(|normalised residual| > {outlier_limit:g})"
                )
        if has_prior:
            fused = fuse(flight, flight_se, np.full(shape, prior), np.full(shape, psd))
            value, se, share = fused.value, fused.std_error, fused.flight_weight
        else:
            known = np.isfinite(flight)
            value = np.where(known, flight, 0.0)
            se, share, psd, src = flight_se, known.astype(float), math.nan, "none"
            warnings.append(f"{name}: no prediction in the aircraft file; "
                            + ("flight fit where estimates reach, 0 elsewhere" if known.any()
                               else "0 everywhere (no flight estimate either)"))  # fmt: skip
        coeffs[name] = Coefficient(
            name=name, grid=g, value=value, std_error=se, prior=prior,
            prior_se=psd, prior_source=src, flight=flight, flight_se=flight_se,
            n_points=count, flight_weight=share,
        )  # fmt: skip
    settings = {
        "rule": "inverse-variance fusion per node of the flight table with the prediction",
        "prior_fraction": fraction, "prior_floor": floor, "outlier_limit": outlier_limit,
        "axes": list(grid.axes), "polar_axes": list(polar_grid.axes),
        "repeat_rule": "bounds scaled by the Birge ratio of repeats when above 1",
        "diagnostics": diagnostics,
    }  # fmt: skip
    return AeroTables(coeffs, points, settings, tuple(warnings))
