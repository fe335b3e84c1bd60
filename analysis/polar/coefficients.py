"""Lift and drag coefficients per sample from accelerometers, air data and thrust.

docs/domain.md section 5: body-axis force coefficients with the thrust removed (thrust line tilted
``tilt`` [rad] above the body x axis), rotated into wind axes:

    CX = (m ax - T cos(tilt)) / (qbar S),  CY = m ay / (qbar S)
    CZ = (m az + T sin(tilt)) / (qbar S)
    CL = -CZ cos(alpha) + CX sin(alpha)
    CD = -CX cos(alpha) - CZ sin(alpha)

(stability axes: lift and drag resolved with alpha only, as in the aerodynamic model of
``ftdb.sim``; samples with a large beta are filtered out before the fit, so CY and beta only
enter through that filter).
ax, ay, az are specific forces [m/s^2] at the CG. Reference: Klein & Morelli (2006) ch. 3.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["lift_drag_coefficients", "wind_axis_specific_force"]


def lift_drag_coefficients(
    *,
    ax: ArrayLike,
    ay: ArrayLike,
    az: ArrayLike,
    alpha: ArrayLike,
    beta: ArrayLike,
    qbar: ArrayLike,
    mass: ArrayLike,
    thrust: ArrayLike,
    s: float,
    tilt: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """CL and CD per sample (stability axes, dimensionless) from specific forces [m/s^2],
    alpha, beta [rad], qbar [Pa], mass [kg], thrust [N], wing area s [m^2], tilt [rad]."""
    qs = np.asarray(qbar, dtype=float) * float(s)
    m = np.asarray(mass, dtype=float)
    t = np.asarray(thrust, dtype=float)
    a = np.asarray(alpha, dtype=float)
    b = np.asarray(beta, dtype=float)
    cx = (m * np.asarray(ax, dtype=float) - t * np.cos(tilt)) / qs
    cy = m * np.asarray(ay, dtype=float) / qs
    cz = (m * np.asarray(az, dtype=float) + t * np.sin(tilt)) / qs
    cl = -cz * np.cos(a) + cx * np.sin(a)
    cd = -cx * np.cos(a) - cz * np.sin(a)
    # beta and CY do not enter stability-axis CL/CD; NaN in either marks the sample unusable.
    bad = ~(np.isfinite(b) & np.isfinite(cy))
    return np.where(bad, np.nan, cl), np.where(bad, np.nan, cd)


def wind_axis_specific_force(
    *, ax: ArrayLike, az: ArrayLike, alpha: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Specific force along the velocity and along the lift direction [m/s^2] (beta = 0).

    Returns (a_x_wind, a_lift) with a_x_wind = ax cos(alpha) + az sin(alpha) and
    a_lift = ax sin(alpha) - az cos(alpha).
    """
    ax = np.asarray(ax, dtype=float)
    az = np.asarray(az, dtype=float)
    a = np.asarray(alpha, dtype=float)
    return ax * np.cos(a) + az * np.sin(a), ax * np.sin(a) - az * np.cos(a)
