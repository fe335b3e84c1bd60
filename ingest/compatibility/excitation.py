"""Excitation test of the air-data scale factors on a single maneuver.

A scale factor K of a sensor reading ``K x + b`` is told from the bias only by the variation
of x. When the reading varies barely more than its noise (beta on a phugoid or a roller
coaster: 0.05 deg about its mean, at the noise level), the fit has nothing to go on but
model error: it can converge to K near 0 with a small standard error (a false ``fail`` of a
healthy vane) or not converge. Such a scale factor is fixed at its prior before the fit.
The noise comes from the data (the spread of the second differences of the channel's own
samples), so data without noise are never held.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ftdb.noise import noise_std

__all__ = ["unexcited_scale_factors"]

# Channels whose scale factor the test applies to (the air-data sensors and the impact pressure).
AIR_DATA = ("alpha", "beta", "vtas", "qc")


def unexcited_scale_factors(
    outputs: Mapping[str, np.ndarray], free: tuple[str, ...], ratio: float
) -> dict[str, str]:
    """``<ch>_scale`` names in ``free`` whose channel's variation about its mean is below
    ``ratio`` times its noise, name -> reason. ``ratio`` <= 0 turns the test off."""
    out: dict[str, str] = {}
    if ratio <= 0:
        return out
    for ch in AIR_DATA:
        name = f"{ch}_scale"
        if name not in free or ch not in outputs:
            continue
        x = np.asarray(outputs[ch], float)
        x = x[np.isfinite(x)]
        sigma = noise_std(x)
        if not np.isfinite(sigma) or sigma <= 0:
            continue
        spread = float(np.std(x))
        if spread < ratio * sigma:
            out[name] = (
                f"not identifiable from this maneuver ({ch} varies {spread / sigma:.1f}x its "
                f"noise, below the {ratio:g}x excitation_ratio)"
            )
    return out
