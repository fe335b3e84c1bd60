"""Direct (non-model) drag polar: CL and CD per sample, then a least-squares polar per Mach band.

Per sample, CL and CD follow from the accelerometers, alpha, beta, thrust, mass and qbar
(``coefficients.lift_drag_coefficients``, docs/domain.md sections 5 and 8). Usable samples
(``filtering.FilterCriteria``) of each Mach band are fitted with

    CD = CD0 + k CL^2                         (regressors 1, CL^2)
    CD = CDmin + k (CL - CL_Dmin)^2           (regressors 1, CL, CL^2, then transformed)

by least squares with standard errors corrected for coloured residuals (Klein & Morelli 2006,
section 5.2.2). The thrust uncertainty (1-sigma fraction) is carried through by refitting
with thrust scaled by 1 +/- sigma on the same samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from analysis.polar.coefficients import lift_drag_coefficients
from analysis.polar.data import PolarManeuver
from analysis.polar.errors import PolarError
from analysis.polar.filtering import (
    REASONS,
    FilterCriteria,
    band_label,
    basic_reasons,
    mach_bands,
    narrow_cl_range,
    reason_counts,
    rejection_summary,
)
from analysis.polar.regression import LsqResult, least_squares
from analysis.polar.result import PolarFit, derived_figures, thrust_spread

__all__ = ["DirectPolarResult", "PolarPoints", "direct_polar", "polar_points"]


@dataclass(frozen=True, eq=False)
class PolarPoints:
    """Per-sample CL-CD points of all maneuvers, concatenated.

    ``flags`` holds the rejection bits of ``filtering.REASONS`` (0 = used in the fit);
    ``band`` is the index into ``DirectPolarResult.bands`` (-1 = in no fitted band).
    """

    maneuver_names: tuple[str, ...]
    maneuver: np.ndarray
    time: np.ndarray
    mach: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    flags: np.ndarray
    band: np.ndarray

    @property
    def usable(self) -> np.ndarray:
        """True for samples used in a fitted band."""
        return (self.flags == 0) & (self.band >= 0)


@dataclass(frozen=True, eq=False)
class DirectPolarResult:
    """Polars per Mach band, the per-sample points, and why samples or bands were dropped."""

    bands: tuple[PolarFit, ...]
    points: PolarPoints
    skipped: tuple[str, ...]
    rejected: dict[str, int]
    criteria: FilterCriteria


def _require_maneuvers_with_thrust(maneuvers: Sequence[PolarManeuver]) -> None:
    if not maneuvers:
        raise PolarError("no maneuvers given")
    for m in maneuvers:
        m.require_thrust()


def _coefficients(
    maneuvers: Sequence[PolarManeuver], *, s: float, tilt: float, thrust_scale: float
) -> tuple[np.ndarray, np.ndarray]:
    cls, cds = [], []
    for m in maneuvers:
        cl, cd = lift_drag_coefficients(
            ax=m.ax,
            ay=m.channel("ay", 0.0),
            az=m.az,
            alpha=m.alpha,
            beta=m.channel("beta", 0.0),
            qbar=m.qbar,
            mass=m.mass,
            thrust=m.thrust * thrust_scale,
            s=s,
            tilt=tilt,
        )
        cls.append(cl)
        cds.append(cd)
    return np.concatenate(cls), np.concatenate(cds)


def polar_points(
    maneuvers: Sequence[PolarManeuver],
    *,
    s: float,
    tilt: float = 0.0,
    criteria: FilterCriteria | None = None,
) -> PolarPoints:
    """Per-sample CL, CD and pre-fit rejection flags (no outlier screening, no bands)."""
    criteria = criteria or FilterCriteria()
    _require_maneuvers_with_thrust(maneuvers)
    cl, cd = _coefficients(maneuvers, s=s, tilt=tilt, thrust_scale=1.0)
    cat = lambda name, fill=None: np.concatenate(  # noqa: E731
        [m.channel(name, fill) for m in maneuvers]
    )
    rates = {}
    for name in ("p", "q", "r"):
        rates[name] = (
            cat(name, np.nan) if any(getattr(m, name) is not None for m in maneuvers) else None
        )
        if rates[name] is not None:
            rates[name] = np.nan_to_num(rates[name], nan=0.0)
    flags = basic_reasons(
        cl=cl,
        cd=cd,
        beta=cat("beta", 0.0),
        qbar=cat("qbar"),
        thrust=np.concatenate([m.thrust for m in maneuvers]),
        p=rates["p"],
        q=rates["q"],
        r=rates["r"],
        criteria=criteria,
    )
    mach = cat("mach")
    flags[~np.isfinite(mach)] |= REASONS["not_finite"]
    return PolarPoints(
        maneuver_names=tuple(m.name for m in maneuvers),
        maneuver=np.concatenate([np.full(m.n, i) for i, m in enumerate(maneuvers)]),
        time=cat("time"),
        mach=mach,
        cl=cl,
        cd=cd,
        flags=flags,
        band=np.full(cl.size, -1),
    )


def _quad(cl: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones_like(cl), cl**2])


def _fit_quadratic(cl: np.ndarray, cd: np.ndarray, seg: np.ndarray) -> LsqResult:
    return least_squares(_quad(cl), cd, segments=seg)


def _offset_form(cl: np.ndarray, cd: np.ndarray, seg: np.ndarray) -> dict[str, float]:
    """CDmin, CL_Dmin, k of CD = CDmin + k (CL - CL_Dmin)^2 with delta-method errors."""
    res = least_squares(np.column_stack([np.ones_like(cl), cl, cl**2]), cd, segments=seg)
    a0, a1, a2 = res.theta
    nan = float("nan")
    if a2 <= 0:
        return dict.fromkeys(
            ("cdmin", "cdmin_se", "cl_dmin", "cl_dmin_se", "k_offset", "k_offset_se"), nan
        )
    cl_dmin = -a1 / (2 * a2)
    cdmin = a0 - a1**2 / (4 * a2)
    g_cl = np.array([0.0, -1 / (2 * a2), a1 / (2 * a2**2)])
    g_cd = np.array([1.0, -a1 / (2 * a2), a1**2 / (4 * a2**2)])
    return {
        "cdmin": float(cdmin),
        "cdmin_se": float(math.sqrt(max(g_cd @ res.cov @ g_cd, 0.0))),
        "cl_dmin": float(cl_dmin),
        "cl_dmin_se": float(math.sqrt(max(g_cl @ res.cov @ g_cl, 0.0))),
        "k_offset": float(a2),
        "k_offset_se": float(res.se[2]),
    }


def _screen_outliers(
    cl: np.ndarray, cd: np.ndarray, seg: np.ndarray, ok: np.ndarray, criteria: FilterCriteria
) -> np.ndarray:
    """Mask of samples surviving iterative robust outlier rejection on CD residuals."""
    keep = ok.copy()
    for _ in range(max(criteria.outlier_iterations, 0)):
        if np.count_nonzero(keep) <= 3:
            break
        theta, *_ = np.linalg.lstsq(_quad(cl[keep]), cd[keep], rcond=None)
        res = cd - _quad(cl) @ theta
        mad = np.median(np.abs(res[keep] - np.median(res[keep])))
        # Floor of 1e-5 in CD: far below flight-data noise, keeps noise-free data intact.
        sigma = max(1.4826 * mad, 1e-5)
        new = ok & (np.abs(res) <= criteria.outlier_sigma * sigma)
        if np.array_equal(new, keep):
            break
        keep = new
    return keep


def direct_polar(
    maneuvers: Sequence[PolarManeuver],
    *,
    s: float,
    aspect_ratio: float,
    tilt: float = 0.0,
    thrust_uncertainty: float = 0.0,
    criteria: FilterCriteria | None = None,
    bands: float | Sequence[tuple[float, float]] | None = None,
) -> DirectPolarResult:
    """Drag polar per Mach band from measured accelerations (direct method).

    s: wing area [m^2]; aspect_ratio: b^2/S; tilt: thrust line above body x [rad];
    thrust_uncertainty: 1-sigma fraction of thrust; bands: None (one band), a band width,
    or (lo, hi) Mach pairs. Samples of all maneuvers are pooled; residual autocorrelation is
    estimated within each maneuver. Raises PolarError for a maneuver without thrust data,
    and, when no band can be fitted, for too few usable samples or too narrow a CL range.
    """
    criteria = criteria or FilterCriteria()
    pts = polar_points(maneuvers, s=s, tilt=tilt, criteria=criteria)
    flags = pts.flags.copy()
    band_idx = np.full(pts.cl.size, -1)
    cl_hi, cd_hi = _coefficients(maneuvers, s=s, tilt=tilt, thrust_scale=1 + thrust_uncertainty)
    cl_lo, cd_lo = _coefficients(maneuvers, s=s, tilt=tilt, thrust_scale=1 - thrust_uncertainty)
    names = pts.maneuver_names
    fits: list[PolarFit] = []
    skipped: list[str] = []
    for lo, hi in mach_bands(pts.mach, bands):
        in_band = (pts.mach >= lo) & (pts.mach < hi)
        ok = in_band & (flags == 0)
        n_ok = int(np.count_nonzero(ok))
        where = band_label(lo, hi, names)
        if n_ok < criteria.min_samples:
            counts = reason_counts(flags[in_band])
            why = ", ".join(f"{k} {v}" for k, v in counts.items() if v)
            skipped.append(
                f"too few usable samples: {n_ok} (need at least {criteria.min_samples}) in "
                f"{where}; {int(np.count_nonzero(in_band))} in band"
                + (f", rejected: {why}" if why else "")
            )
            continue
        keep = _screen_outliers(pts.cl, pts.cd, pts.maneuver, ok, criteria)
        flags[ok & ~keep] |= REASONS["outlier"]
        n_keep = int(np.count_nonzero(keep))
        if n_keep < criteria.min_samples:
            skipped.append(
                f"too few usable samples after outlier rejection: {n_keep} "
                f"(need at least {criteria.min_samples}) in {where}"
            )
            continue
        cl, cd, seg = pts.cl[keep], pts.cd[keep], pts.maneuver[keep]
        narrow = narrow_cl_range(cl, criteria, where)
        if narrow is not None:
            skipped.append(narrow)
            continue
        fit = _fit_quadratic(cl, cd, seg)
        cd0, k = (float(v) for v in fit.theta)
        fig = derived_figures(cd0, k, fit.cov, aspect_ratio)
        hi_fit = np.linalg.lstsq(_quad(cl_hi[keep]), cd_hi[keep], rcond=None)[0]
        lo_fit = np.linalg.lstsq(_quad(cl_lo[keep]), cd_lo[keep], rcond=None)[0]
        used = tuple(names[i] for i in np.unique(seg))
        band_idx[keep] = len(fits)
        fits.append(
            PolarFit(
                method="direct",
                mach_lo=lo,
                mach_hi=hi,
                mach_mean=float(np.mean(pts.mach[keep])),
                n_samples=n_keep,
                cl_min=float(cl.min()),
                cl_max=float(cl.max()),
                cd0=cd0,
                cd0_se=float(fit.se[0]),
                k=k,
                k_se=float(fit.se[1]),
                cov_cd0_k=float(fit.cov[0, 1]),
                **fig,
                **_offset_form(cl, cd, seg),
                r2=fit.r2,
                rms=float(np.sqrt(np.mean(fit.residuals**2))),
                se_white_ratio=float(fit.se[0] / fit.se_white[0]),
                thrust_uncertainty=float(thrust_uncertainty),
                **thrust_spread(hi_fit, lo_fit, fit.cov, aspect_ratio),
                maneuvers=used,
                rejections=rejection_summary(flags[in_band]),
            )
        )
    if not fits:
        raise PolarError(skipped[0] if skipped else "no Mach band with usable samples")
    points = PolarPoints(
        maneuver_names=names,
        maneuver=pts.maneuver,
        time=pts.time,
        mach=pts.mach,
        cl=pts.cl,
        cd=pts.cd,
        flags=flags,
        band=band_idx,
    )
    return DirectPolarResult(
        bands=tuple(fits),
        points=points,
        skipped=tuple(skipped),
        rejected=reason_counts(flags),
        criteria=criteria,
    )
