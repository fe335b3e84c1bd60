"""Table exports: CSV (one row per coefficient and grid node) and NumPy ``.npz`` with a small
loader that interpolates like the database.

CSV columns: ``coefficient``, the axis columns (SI: alpha rad, Mach, altitude m, qbar Pa),
``value``, ``std_error``, ``prior``, ``prior_se``, ``flight``, ``flight_se`` (empty where no
flight data), ``n_points``, ``flight_weight``. The ``.npz`` holds per coefficient
``<name>/value``, ``<name>/std_error`` and ``<name>/axes`` (axis names) with
``<name>/bp/<axis>`` the breakpoints; :func:`load_npz` gives back callables.
"""

from __future__ import annotations

import csv
import itertools
from collections.abc import Callable
from pathlib import Path

import numpy as np

from analysis.aero.database import AeroTables
from analysis.aero.fit import Grid

COLUMNS = ("value", "std_error", "prior", "prior_se", "flight", "flight_se", "n_points",
           "flight_weight")  # fmt: skip


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.10g}"


def write_csv(tables: AeroTables, path: str | Path) -> Path:
    """Write the CSV (module docstring); one file for every coefficient."""
    axes = sorted({a for c in tables.coefficients.values() for a in c.grid.axes},
                  key=lambda a: ("alpha", "mach", "altitude", "qbar").index(a))  # fmt: skip
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["coefficient", *axes, *COLUMNS])
        for name, c in tables.coefficients.items():
            g = c.grid
            for idx in itertools.product(*(range(n) for n in g.shape)):
                at = dict(
                    zip(g.axes, (g.breakpoints[d][i] for d, i in enumerate(idx)), strict=True)
                )
                vals = [c.value[idx], c.std_error[idx], c.prior, c.prior_se, c.flight[idx],
                        c.flight_se[idx], c.n_points[idx], c.flight_weight[idx]]  # fmt: skip
                w.writerow([name, *(_fmt(at[a]) if a in at else "" for a in axes),
                            *(_fmt(float(v)) for v in vals)])  # fmt: skip
    tmp.replace(path)
    return path


def write_npz(tables: AeroTables, path: str | Path) -> Path:
    """Write the ``.npz`` (module docstring)."""
    arrays: dict[str, np.ndarray] = {}
    for name, c in tables.coefficients.items():
        arrays[f"{name}/value"] = c.value
        arrays[f"{name}/std_error"] = c.std_error
        arrays[f"{name}/axes"] = np.asarray(c.grid.axes)
        for a, bp in zip(c.grid.axes, c.grid.breakpoints, strict=True):
            arrays[f"{name}/bp/{a}"] = np.asarray(bp, float)
    path = Path(path)
    with path.open("wb") as f:
        np.savez(f, **arrays)
    return path


def load_npz(path: str | Path) -> dict[str, Callable[..., float]]:
    """Coefficient name -> f(**condition) interpolating its table (multilinear, clamped)."""
    data = np.load(Path(path))
    names = sorted({k.split("/")[0] for k in data.files})
    out: dict[str, Callable[..., float]] = {}
    for name in names:
        axes = tuple(str(a) for a in data[f"{name}/axes"])
        grid = Grid(axes, tuple(tuple(data[f"{name}/bp/{a}"]) for a in axes))
        value = np.array(data[f"{name}/value"])

        def f(_g: Grid = grid, _v: np.ndarray = value, **cond: float) -> float:
            x = np.array([[float(cond[a]) for a in _g.axes]])
            return float(_g.interpolate(_v, x)[0])

        out[name] = f
    return out
