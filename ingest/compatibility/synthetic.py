"""Kinematically exact synthetic flights with known sensor errors, for tests and benchmarks.

The truth is built independently of the reconstruction model: body rates and inertial body
velocities are smooth analytic functions of time; the attitude and altitude come from
integrating the Euler-angle and altitude equations of docs/domain.md section 4 with
``scipy.integrate.solve_ivp`` (DOP853, tight tolerances); the specific force follows from the
velocity equations, ``ax = u' - r v + q w + g sin(theta)`` etc. Sensor readings are then
``K * true + b + noise`` (vanes and accelerometers at their lever arms, vane angles those
of V + omega x r_v).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import cumulative_simpson, solve_ivp

from .config import SensorGeometry
from .kinematics import probe_speed, vane_angles, wrap_angle

__all__ = ["DEFAULT_NOISE", "SyntheticFlight", "kinematic_flight"]

DEFAULT_NOISE: dict[str, float] = {
    "ax": 0.0,
    "ay": 0.0,
    "az": 0.0,
    "p": 0.0,
    "q": 0.0,
    "r": 0.0,
    "alpha": 0.002,
    "beta": 0.002,
    "vtas": 0.3,
    "phi": 0.003,
    "theta": 0.003,
    "psi": 0.003,
    "h": 1.0,
    "vn": 0.1,
    "ve": 0.1,
    "vd": 0.1,
}


@dataclass(frozen=True)
class SyntheticFlight:
    """Sample times [s], measured channels and true signals (SI, canonical names)."""

    t: np.ndarray
    measured: dict[str, np.ndarray]
    true: dict[str, np.ndarray]
    errors: dict[str, float] = field(default_factory=dict)


def _pulses(t: np.ndarray, centres, widths, amps) -> tuple[np.ndarray, np.ndarray]:
    """Sum of Gaussian-derivative (doublet-like, zero-mean) pulses and its time derivative."""
    y = np.zeros_like(t)
    dy = np.zeros_like(t)
    for tc, s, a in zip(centres, widths, amps, strict=True):
        x = (t - tc) / s
        g = np.exp(-0.5 * x**2)
        y += a * x * g * 1.6487  # peak amplitude a
        dy += a * 1.6487 * (1 - x**2) * g / s
    return y, dy


def kinematic_flight(
    *,
    duration: float = 60.0,
    rate: float = 50.0,
    speed: float = 100.0,
    altitude: float = 3000.0,
    heading: float = 0.3,
    alpha0: float = 0.06,
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
    errors: Mapping[str, float] | None = None,
    noise: Mapping[str, float] | None = None,
    geometry: SensorGeometry | None = None,
    amplitude: float = 1.0,
    speed_change: float = 8.0,
    gravity: float = 9.80665,
    seed: int = 0,
) -> SyntheticFlight:
    """A maneuver with pitch, roll and yaw doublets and a speed change.

    ``errors`` holds sensor errors by parameter name (``az_bias``, ``alpha_scale``, ...; scale
    factors default to 1, biases to 0); ``noise`` 1-sigma white noise per channel (SI), default
    ``DEFAULT_NOISE``; ``amplitude`` scales the rate and flow-angle
    excitations, ``speed_change`` [m/s] is the amplitude of a sinusoidal airspeed change over the
    maneuver; ``wind`` (north, east, down) [m/s].
    """
    rng = np.random.default_rng(seed)
    errors = dict(errors or {})
    noise = {**DEFAULT_NOISE, **(noise or {})}
    geometry = geometry or SensorGeometry()
    n = int(round(duration * rate)) + 1
    t = np.arange(n) / rate
    d = duration
    # Pulse timings scale with the duration; amplitudes in rad/s.
    specs = (
        ([0.25 * d, 0.65 * d], [1.2, 1.5], [0.25 * amplitude, -0.2 * amplitude]),
        (
            [0.12 * d, 0.45 * d, 0.8 * d],
            [0.8, 1.0, 0.7],
            [0.1 * amplitude, -0.08 * amplitude, 0.06 * amplitude],
        ),
        ([0.35 * d, 0.72 * d], [1.5, 1.0], [0.08 * amplitude, -0.06 * amplitude]),
    )

    def rates_exact(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body rates (3, n) [rad/s] and their derivatives [rad/s^2] at times tt."""
        tt = np.atleast_1d(np.asarray(tt, float))
        vals = [_pulses(tt, *spec) for spec in specs]
        return np.array([v[0] for v in vals]), np.array([v[1] for v in vals])

    # Air-relative speed, angle of attack and sideslip histories (smooth, analytic).
    om = 2 * np.pi / d
    vt = speed + speed_change * np.sin(om * t)
    vtd = speed_change * om * np.cos(om * t)
    al, ald = _pulses(
        t,
        [0.12 * d + 0.5, 0.45 * d + 0.5, 0.8 * d + 0.6],
        [0.9, 1.1, 0.8],
        [0.03 * amplitude, -0.025 * amplitude, 0.02 * amplitude],
    )
    al, ald = al + alpha0, ald
    be, bed = _pulses(
        t, [0.35 * d + 0.5, 0.72 * d + 0.4], [1.4, 1.1], [0.03 * amplitude, -0.025 * amplitude]
    )

    flat = [[(tc, sw, a * 1.6487) for tc, sw, a in zip(*spec, strict=True)] for spec in specs]

    def rate_scalar(tt: float, pulses) -> float:
        out = 0.0
        for tc, sw, a in pulses:
            x = (tt - tc) / sw
            out += a * x * math.exp(-0.5 * x * x)
        return out

    def state_rhs(tt, x):
        phi, theta = x[0], x[1]
        p, q, r = (rate_scalar(tt, pulses) for pulses in flat)
        sf, cf = math.sin(phi), math.cos(phi)
        return [
            p + math.tan(theta) * (q * sf + r * cf),
            q * cf - r * sf,
            (q * sf + r * cf) / math.cos(theta),
            0.0,
        ]

    theta0 = alpha0 + 0.01
    sol = solve_ivp(
        state_rhs,
        (0.0, d),
        [0.0, theta0, heading, 0.0],
        t_eval=t,
        method="DOP853",
        rtol=1e-11,
        atol=1e-12,
    )
    phi, theta, psi = sol.y[0], sol.y[1], sol.y[2]
    (p, q, r), wdot = rates_exact(t)
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
    )
    # Body-to-NED direction cosines.
    c = np.array(
        [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ]
    )
    # Air-relative body velocity and its derivative.
    ua, va, wa = vt * np.cos(al) * np.cos(be), vt * np.sin(be), vt * np.sin(al) * np.cos(be)
    uad = (
        vtd * np.cos(al) * np.cos(be)
        - vt * np.sin(al) * ald * np.cos(be)
        - vt * np.cos(al) * np.sin(be) * bed
    )
    vad = vtd * np.sin(be) + vt * np.cos(be) * bed
    wad = (
        vtd * np.sin(al) * np.cos(be)
        + vt * np.cos(al) * ald * np.cos(be)
        - vt * np.sin(al) * np.sin(be) * bed
    )
    # Wind in body axes: W_b = C^T W_n, d/dt W_b = -omega x W_b (W_n constant).
    wn = np.asarray(wind, float)
    wb = np.einsum("jin,j->in", c, wn)
    om_b = np.array([p, q, r])
    wbd = -np.cross(om_b.T, wb.T).T
    u, v, w = ua + wb[0], va + wb[1], wa + wb[2]
    ud, vd_, wd = uad + wbd[0], vad + wbd[1], wad + wbd[2]
    g = gravity
    ax = ud - r * v + q * w + g * st
    ay = vd_ - p * w + r * u - g * ct * sf
    az = wd - q * u + p * v - g * ct * cf
    vel_n = np.einsum("ijn,jn->in", c, np.array([u, v, w]))
    # Altitude from h' = -vd, integrated on a fine grid (Simpson-accurate via cumulative sums).

    h = altitude - cumulative_simpson(vel_n[2], x=t, initial=0.0)

    true = {
        "alpha": al,
        "beta": be,
        "vtas": vt,
        "phi": phi,
        "theta": theta,
        "psi": psi,
        "h": h,
        "ax": ax,
        "ay": ay,
        "az": az,
        "p": p,
        "q": q,
        "r": r,
        "vn": vel_n[0],
        "ve": vel_n[1],
        "vd": vel_n[2],
    }

    def err(name: str, default: float) -> float:
        return float(errors.get(name, default))

    def nz(ch: str) -> np.ndarray:
        return noise.get(ch, 0.0) * rng.standard_normal(n)

    meas: dict[str, np.ndarray] = {}
    r_acc = np.asarray(geometry.accelerometer, float)
    f_acc = (
        np.array([ax, ay, az]).T
        + np.cross(wdot.T, r_acc)
        + np.cross(om_b.T, np.cross(om_b.T, r_acc))
    )
    for i, ch in enumerate(("ax", "ay", "az")):
        meas[ch] = err(f"{ch}_scale", 1.0) * f_acc[:, i] + err(f"{ch}_bias", 0.0) + nz(ch)
    for ch, val in (("p", p), ("q", q), ("r", r)):
        meas[ch] = err(f"{ch}_scale", 1.0) * val + err(f"{ch}_bias", 0.0) + nz(ch)
    alpha_v = vane_angles(ua, va, wa, p, q, r, geometry.alpha_vane)[0]
    beta_v = vane_angles(ua, va, wa, p, q, r, geometry.beta_vane)[1]
    meas["alpha_vane"] = err("alpha_scale", 1.0) * alpha_v + err("alpha_bias", 0.0) + nz("alpha")
    meas["beta_vane"] = err("beta_scale", 1.0) * beta_v + err("beta_bias", 0.0) + nz("beta")
    vt_probe = probe_speed(ua, va, wa, p, q, r, geometry.pitot)
    meas["vtas"] = err("vtas_scale", 1.0) * vt_probe + err("vtas_bias", 0.0) + nz("vtas")
    for ch, val in (("phi", phi), ("theta", theta)):
        meas[ch] = val + err(f"{ch}_bias", 0.0) + nz(ch)
    meas["psi"] = wrap_angle(psi + err("psi_bias", 0.0) + nz("psi"))
    meas["h"] = h + err("h_bias", 0.0) + nz("h")
    vel_ant = vel_n + np.einsum("ijn,nj->in", c, np.cross(om_b.T, np.asarray(geometry.gps_antenna)))
    for i, ch in enumerate(("vn", "ve", "vd")):
        meas[ch] = vel_ant[i] + nz(ch)
    return SyntheticFlight(t=t, measured=meas, true=true, errors=errors)
