"""Result types shared by the direct and the model-based polar methods, and derived figures.

For CD = CD0 + k CL^2 (docs/domain.md, drag polar):
    e = 1 / (pi k AR),  (L/D)max = 1 / (2 sqrt(CD0 k)),  CL at (L/D)max = sqrt(CD0 / k).
Standard errors of the derived figures follow by the delta method from cov(CD0, k).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["ModelFitDetail", "PolarFit", "derived_figures", "thrust_spread"]

Z95 = 1.959963984540054


@dataclass(frozen=True)
class ModelFitDetail:
    """Output-error details of a model-based fit (per Mach band)."""

    parameter_names: tuple[str, ...]
    values: tuple[float, ...]
    crb: tuple[float, ...]  # Cramer-Rao bounds (1-sigma), white-residual assumption
    crb_corrected: tuple[float, ...]  # corrected for coloured residuals
    outputs: tuple[str, ...]
    residual_rms: tuple[float, ...]
    tic: tuple[float, ...]  # Theil inequality coefficient per output
    iterations: int
    converged: bool
    cost: float
    maneuvers: tuple[str, ...]


@dataclass(frozen=True)
class PolarFit:
    """A drag polar CD = CD0 + k CL^2 (and the offset form) for one Mach band.

    Standard errors ``*_se`` are 1-sigma statistical (coloured-residual corrected);
    ``thrust_d*`` are the changes of the estimate for +1 sigma thrust (half the spread of the
    +1 sigma and -1 sigma refits); ``*_total_se`` combine both in quadrature. The offset form
    CD = CDmin + k_offset (CL - CL_Dmin)^2 is NaN when the method does not estimate it.
    """

    method: str
    mach_lo: float
    mach_hi: float
    mach_mean: float
    n_samples: int
    cl_min: float
    cl_max: float
    cd0: float
    cd0_se: float
    k: float
    k_se: float
    cov_cd0_k: float
    e: float
    e_se: float
    ld_max: float
    ld_max_se: float
    cl_ld_max: float
    cl_ld_max_se: float
    cdmin: float = math.nan
    cdmin_se: float = math.nan
    cl_dmin: float = math.nan
    cl_dmin_se: float = math.nan
    k_offset: float = math.nan
    k_offset_se: float = math.nan
    r2: float = math.nan
    rms: float = math.nan
    se_white_ratio: float = math.nan  # corrected / white standard error of CD0
    thrust_uncertainty: float = 0.0
    thrust_dcd0: float = 0.0
    thrust_dk: float = 0.0
    thrust_de: float = 0.0
    maneuvers: tuple[str, ...] = ()
    model: ModelFitDetail | None = field(default=None, compare=False)
    #: Samples of the band and why they were not used (``filtering.rejection_summary``);
    #: empty when the method does not screen samples one by one.
    rejections: dict[str, object] = field(default_factory=dict, compare=False)

    @property
    def cd0_total_se(self) -> float:
        """1-sigma of CD0 with statistical and thrust uncertainty combined."""
        return math.hypot(self.cd0_se, self.thrust_dcd0)

    @property
    def k_total_se(self) -> float:
        """1-sigma of k with statistical and thrust uncertainty combined."""
        return math.hypot(self.k_se, self.thrust_dk)

    @property
    def e_total_se(self) -> float:
        """1-sigma of Oswald e with statistical and thrust uncertainty combined."""
        return math.hypot(self.e_se, self.thrust_de)

    def ci95(self, name: str) -> tuple[float, float]:
        """95 % confidence interval (normal) of ``cd0``, ``k``, ``e``, ``ld_max``, ... ."""
        value = getattr(self, name)
        se = getattr(self, name + "_se")
        return value - Z95 * se, value + Z95 * se

    def to_dict(self) -> dict[str, object]:
        """Plain-JSON view (floats, strings, lists), including the total uncertainties."""
        out: dict[str, object] = {}
        for key, value in self.__dict__.items():
            if key == "model":
                out[key] = None if value is None else dict(value.__dict__)
            elif key == "rejections":
                out[key] = dict(value)
            elif isinstance(value, tuple):
                out[key] = list(value)
            else:
                out[key] = value
        out["cd0_total_se"] = self.cd0_total_se
        out["k_total_se"] = self.k_total_se
        out["e_total_se"] = self.e_total_se
        return out


def derived_figures(cd0: float, k: float, cov: np.ndarray, aspect_ratio: float) -> dict[str, float]:
    """e, (L/D)max and its CL, with delta-method standard errors, from CD0, k and cov(CD0, k)."""
    cov = np.asarray(cov, dtype=float)
    nan = float("nan")
    out = {k_: nan for k_ in ("e", "e_se", "ld_max", "ld_max_se", "cl_ld_max", "cl_ld_max_se")}
    if k > 0 and aspect_ratio > 0:
        e = 1.0 / (math.pi * k * aspect_ratio)
        out["e"] = e
        out["e_se"] = e * math.sqrt(max(cov[1, 1], 0.0)) / k
    if k > 0 and cd0 > 0:
        ld = 0.5 / math.sqrt(cd0 * k)
        g_ld = np.array([-0.5 * ld / cd0, -0.5 * ld / k])
        cl = math.sqrt(cd0 / k)
        g_cl = np.array([0.5 * cl / cd0, -0.5 * cl / k])
        out["ld_max"] = ld
        out["ld_max_se"] = float(math.sqrt(max(g_ld @ cov @ g_ld, 0.0)))
        out["cl_ld_max"] = cl
        out["cl_ld_max_se"] = float(math.sqrt(max(g_cl @ cov @ g_cl, 0.0)))
    return out


def thrust_spread(
    plus: Sequence[float], minus: Sequence[float], cov: np.ndarray, aspect_ratio: float
) -> dict[str, float]:
    """``thrust_dcd0``, ``thrust_dk``, ``thrust_de``: half the spread of the (CD0, k) refits with
    thrust x (1 + sigma) (``plus``) and x (1 - sigma) (``minus``); ``cov``: cov(CD0, k)."""
    e_plus = derived_figures(plus[0], plus[1], cov, aspect_ratio)["e"]
    e_minus = derived_figures(minus[0], minus[1], cov, aspect_ratio)["e"]
    return {
        "thrust_dcd0": float(abs(plus[0] - minus[0]) / 2),
        "thrust_dk": float(abs(plus[1] - minus[1]) / 2),
        "thrust_de": float(abs(e_plus - e_minus) / 2) if math.isfinite(e_plus - e_minus) else 0.0,
    }
