"""Kinematic consistency of the simulated true signals (docs/domain.md section 4).

The numerical time derivatives of the integrated states must satisfy the flight-path
reconstruction equations with the output specific forces and rates (Klein & Morelli 2006,
sec. 10.2; Jategaonkar 2015, ch. 10), and the air-data outputs must satisfy the ISA relations.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from ftdb import atmosphere as isa
from ftdb.sim import get_aircraft, inputs, simulate, trim

G = isa.G0


@functools.cache
def _maneuver(name: str, wind=(0.0, 0.0, 0.0), turbulence=None):
    """Trim and a 30 s multisine response (shared between tests; do not modify)."""
    ac = get_aircraft(name)
    h, v = (1500.0, 60.0) if name == "ftdb-light" else (6000.0, 190.0)
    tp = trim(ac, altitude=h, vtas=v)
    de, da, dr = inputs.multisine_axes(np.arange(0, 30.0, 0.005), t0=1.0, period=12.0,
                                       harmonics=range(1, 16), n_axes=3,
                                       amplitudes=(0.01, 0.03, 0.03))  # fmt: skip
    return ac, tp, simulate(ac, tp, duration=30.0 - 0.005, dt=0.005, rate=200.0,
                            inputs={"de": de, "da": da, "dr": dr}, wind=wind,
                            turbulence=turbulence, seed=3)  # fmt: skip


def _d(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.gradient(y, t, edge_order=2)


@pytest.mark.parametrize("name", ["ftdb-light", "ftdb-jet"])
@pytest.mark.parametrize(
    ("wind", "turbulence", "tol"),
    [((0.0, 0.0, 0.0), None, 1e-4), ((6.0, -4.0, 0.5), None, 1e-4), ((6.0, -4.0, 0.5), 0.5, 5e-3)],
)
def test_flight_path_equations_hold_on_true_signals(name, wind, turbulence, tol):
    """Turbulent gusts are rough at the step scale; RK4 saw them at the half steps too, so
    the trapezoidal check on the output samples is looser there."""
    ac, tp, res = _maneuver(name, wind=wind, turbulence=turbulence)
    s, t = res.true, res.t
    u, v, w, p, q, r = (s[k] for k in ("u", "v", "w", "p", "q", "r"))
    phi, th = s["phi"], s["theta"]
    sl = slice(5, -5)
    rhs = {
        "u": r * v - q * w - G * np.sin(th) + s["ax"],
        "v": p * w - r * u + G * np.cos(th) * np.sin(phi) + s["ay"],
        "w": q * u - p * v + G * np.cos(th) * np.cos(phi) + s["az"],
        "phi": p + np.tan(th) * (q * np.sin(phi) + r * np.cos(phi)),
        "theta": q * np.cos(phi) - r * np.sin(phi),
        "psi": (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th),
        "h": u * np.sin(th) - v * np.cos(th) * np.sin(phi) - w * np.cos(th) * np.cos(phi),
        "p": s["pdot"], "q": s["qdot"], "r": s["rdot"],
    }  # fmt: skip
    # the motion is excited: rates of several deg/s and accelerations well above the tolerance
    assert np.abs(q).max() > math.radians(2.0) and np.abs(p).max() > math.radians(2.0)
    # integral form (turbulent gusts are not differentiable): x(t) - x(0) = int xdot dt,
    # trapezoidal rule at 200 Hz, compared with the excursion of each signal
    rhs["xn"], rhs["ye"] = s["vn"], s["ve"]
    for key, expected in rhs.items():
        integral = cumulative_trapezoid(expected, t, initial=0.0)
        err = np.abs(s[key] - s[key][0] - integral).max()
        scale = max(np.ptp(s[key]), 1e-3)
        assert err < tol * scale + 1e-7, (key, err, scale)
    # pointwise derivatives where the signals are smooth (no turbulence)
    if turbulence is None:
        for key in ("theta", "phi", "h", "u", "w"):
            err = np.abs(_d(t, s[key]) - rhs[key])[sl].max()
            assert err < 2e-4 * max(np.abs(rhs[key]).max(), 1e-3), key


def test_air_relative_angles_and_speed():
    wind = (6.0, -4.0, 0.5)
    _, _, res = _maneuver("ftdb-light", wind=wind, turbulence=0.5)
    s = res.true
    phi, th, psi = s["phi"], s["theta"], s["psi"]
    # NED wind in body axes (Euler 3-2-1) plus the recorded gust
    sf, cf, st, ct, sp, cp = (np.sin(phi), np.cos(phi), np.sin(th), np.cos(th), np.sin(psi),
                              np.cos(psi))  # fmt: skip
    wn, we, wd = wind
    wbx = ct * cp * wn + ct * sp * we - st * wd
    wby = (sf * st * cp - cf * sp) * wn + (sf * st * sp + cf * cp) * we + sf * ct * wd
    wbz = (cf * st * cp + sf * sp) * wn + (cf * st * sp - sf * cp) * we + cf * ct * wd
    ua, va, wa = s["u"] - wbx - s["u_gust"], s["v"] - wby - s["v_gust"], s["w"] - wbz - s["w_gust"]
    vt = np.sqrt(ua**2 + va**2 + wa**2)
    np.testing.assert_allclose(s["vtas"], vt, rtol=1e-12)
    np.testing.assert_allclose(s["alpha"], np.arctan2(wa, ua), atol=1e-12)
    np.testing.assert_allclose(s["beta"], np.arcsin(va / vt), atol=1e-12)
    np.testing.assert_allclose(ua, vt * np.cos(s["alpha"]) * np.cos(s["beta"]), rtol=1e-12)
    assert np.std(s["w_gust"]) > 0.2  # turbulence really was on


def test_air_data_outputs_follow_isa():
    _, _, res = _maneuver("ftdb-jet", wind=(0.0, 0.0, 0.0), turbulence=None)
    s = res.true
    np.testing.assert_allclose(s["ps"], isa.pressure(s["h"]), rtol=1e-12)
    np.testing.assert_allclose(isa.mach_from_pressures(s["qc"], s["ps"]), s["mach"], rtol=1e-9)
    np.testing.assert_allclose(s["qbar"], isa.dynamic_pressure(s["ps"], s["mach"]), rtol=1e-9)
    np.testing.assert_allclose(s["pt"] - s["ps"], s["qc"], rtol=1e-12)
    np.testing.assert_allclose(s["vcas"], isa.cas_from_qc(s["qc"]), rtol=1e-12)
    np.testing.assert_allclose(s["tt"], isa.total_temperature(s["sat"], s["mach"]), rtol=1e-12)
    np.testing.assert_allclose(s["nz"], -s["az"] / G, rtol=1e-12)
    np.testing.assert_allclose(isa.pressure_altitude(s["ps"]), s["h"], atol=1e-6)
