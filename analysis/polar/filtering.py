"""Sample-usability criteria for drag-polar points, and Mach banding.

A sample is unusable when any channel it needs is not finite, |beta| exceeds ``max_beta``,
qbar is below ``min_qbar``, a body rate exceeds its limit, or (after a first fit) its CD
residual is an outlier beyond ``outlier_sigma`` robust standard deviations (1.4826 x median
absolute deviation). Each rejected sample carries a bit naming its first reasons; results
report the counts per reason (``rejection_summary``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "REASONS",
    "FilterCriteria",
    "mach_bands",
    "reason_counts",
    "rejection_summary",
]

# Bit flags of the rejection reasons.
REASONS: dict[str, int] = {
    "not_finite": 1,
    "beta": 2,
    "qbar": 4,
    "rates": 8,
    "thrust": 16,
    "outlier": 32,
}


@dataclass(frozen=True)
class FilterCriteria:
    """Thresholds for usable samples and for a usable polar (SI units, rad, rad/s, Pa).

    min_cl_range: smallest CL spread (max - min over usable samples) a band must cover;
    min_samples: fewest usable samples per band.
    """

    max_beta: float = math.radians(3.0)
    min_qbar: float = 1000.0
    max_p: float = math.radians(20.0)
    max_q: float = math.radians(15.0)
    max_r: float = math.radians(15.0)
    outlier_sigma: float = 4.0
    outlier_iterations: int = 3
    min_samples: int = 50
    min_cl_range: float = 0.15

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not value >= 0 or (name == "outlier_sigma" and value == 0):
                least = "> 0" if name == "outlier_sigma" else ">= 0"
                raise ValueError(f"polar criterion {name} must be {least}, got {value!r}")
        if self.min_samples < 1:
            raise ValueError(f"polar criterion min_samples must be >= 1, got {self.min_samples}")

    def replace(self, **overrides: float | int | None) -> FilterCriteria:
        """A copy with the given thresholds changed (None keeps the current one)."""
        given = {k: v for k, v in overrides.items() if v is not None}
        unknown = sorted(set(given) - set(self.__dict__))
        if unknown:
            raise ValueError(f"unknown polar criteria {', '.join(unknown)}")
        return dataclasses.replace(self, **given)


def basic_reasons(
    *,
    cl: np.ndarray,
    cd: np.ndarray,
    beta: np.ndarray,
    qbar: np.ndarray,
    thrust: np.ndarray,
    p: np.ndarray | None,
    q: np.ndarray | None,
    r: np.ndarray | None,
    criteria: FilterCriteria,
) -> np.ndarray:
    """Rejection bit flags per sample, before outlier screening (0 = usable)."""
    flags = np.zeros(cl.size, dtype=np.int64)
    flags[~np.isfinite(thrust)] |= REASONS["thrust"]
    bad = ~(np.isfinite(cl) & np.isfinite(cd) & np.isfinite(beta) & np.isfinite(qbar))
    flags[bad & np.isfinite(thrust)] |= REASONS["not_finite"]
    with np.errstate(invalid="ignore"):
        flags[np.abs(beta) > criteria.max_beta] |= REASONS["beta"]
        flags[qbar < criteria.min_qbar] |= REASONS["qbar"]
        for rate, limit in ((p, criteria.max_p), (q, criteria.max_q), (r, criteria.max_r)):
            if rate is not None:
                flags[np.abs(rate) > limit] |= REASONS["rates"]
    return flags


def reason_counts(flags: np.ndarray) -> dict[str, int]:
    """Number of samples rejected for each reason (a sample may count under several)."""
    return {name: int(np.count_nonzero(flags & bit)) for name, bit in REASONS.items()}


def rejection_summary(flags: np.ndarray) -> dict[str, object]:
    """``samples``, ``rejected`` (samples with any reason) and ``by_reason`` (reason -> count,
    a sample may count under several) of a set of rejection flags."""
    return {
        "samples": int(flags.size),
        "rejected": int(np.count_nonzero(flags)),
        "by_reason": reason_counts(flags),
    }


def mach_bands(
    mach: np.ndarray, bands: float | Sequence[tuple[float, float]] | None
) -> list[tuple[float, float]]:
    """Mach bands [lo, hi) to fit: None -> one band over all; a float -> bands of that width
    aligned on multiples of it; a sequence -> those (lo, hi) pairs."""
    finite = mach[np.isfinite(mach)]
    if finite.size == 0:
        return []
    if bands is None:
        return [(float(finite.min()), float(np.nextafter(finite.max(), np.inf)))]
    if isinstance(bands, (int, float)):
        width = float(bands)
        if width <= 0:
            raise ValueError("Mach band width must be positive")
        lo = math.floor(finite.min() / width)
        hi = math.floor(finite.max() / width)
        return [(i * width, (i + 1) * width) for i in range(lo, hi + 1)]
    return [(float(a), float(b)) for a, b in bands]


def band_label(lo: float, hi: float, maneuvers: Sequence[str]) -> str:
    """``"Mach band [lo, hi) of maneuver(s) a, b"``: where a skip message applies."""
    return f"Mach band [{lo:.3f}, {hi:.3f}) of maneuver(s) {', '.join(maneuvers)}"


def narrow_cl_range(cl: np.ndarray, criteria: FilterCriteria, where: str) -> str | None:
    """Why the usable samples ``cl`` of a band cannot give a polar, None when their CL range
    reaches ``criteria.min_cl_range``."""
    cl_range = float(cl.max() - cl.min())
    if cl_range >= criteria.min_cl_range:
        return None
    return (
        f"CL range too narrow: {cl_range:.3f} (need at least {criteria.min_cl_range:.3f})"
        f" in {where}; fly a larger load-factor or speed sweep"
    )
