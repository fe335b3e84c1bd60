"""Aerodynamic coefficients recomputed from simulated outputs match the model.

Forces and moments from docs/domain.md section 5 (Klein & Morelli 2006, sec. 5.1 and eq. 3.33-3.35)
with mass, thrust, tilt and inertias from the truth; the recorded angular accelerations, and
alpha-dot from numerical differentiation of the noise-free alpha. Then an equation-error
least-squares fit of the pitching moment recovers Cm_alpha, Cm_q, Cm_de
(Klein & Morelli 2006, ch. 5).
"""

from __future__ import annotations

import numpy as np
import pytest

from ftdb.sim import get_aircraft, inputs, simulate, trim


def _run(name: str):
    ac = get_aircraft(name)
    h, v, cfg = (1500.0, 60.0, "clean") if name == "ftdb-light" else (3000.0, 90.0, "approach")
    tp = trim(ac, altitude=h, vtas=v, config=cfg)
    res = simulate(ac, tp, duration=20.0, dt=0.005, rate=200.0, inputs={
        "de": lambda t: inputs.multistep(t, t0=1.0, dt=0.4, amplitude=0.02),
        "da": lambda t: inputs.doublet(t, t0=6.0, dt=1.0, amplitude=0.03),
        "dr": lambda t: inputs.doublet(t, t0=10.0, dt=0.8, amplitude=0.03),
        "throttle": lambda t: inputs.pulse(t, t0=14.0, width=3.0, amplitude=0.1),
    })  # fmt: skip
    return ac, tp, res


@pytest.mark.parametrize("name", ["ftdb-light", "ftdb-jet"])
def test_coefficients_from_measurement_equations_match_model(name):
    ac, tp, res = _run(name)
    s, t = res.true, res.t
    cfg = ac.config(tp.config)
    a = ac.aero_for(cfg)
    m, tilt, arm = s["mass"], ac.thrust.tilt, ac.thrust.arm
    ix, iy, iz, ixz = cfg.ix, cfg.iy, cfg.iz, cfg.ixz
    qs = s["qbar"] * ac.s
    thr = s["thrust"]
    d = lambda y: np.gradient(y, t, edge_order=2)  # noqa: E731
    p, q, r = s["p"], s["q"], s["r"]
    # recorded angular accelerations; alpha-dot by numerical differentiation (independent)
    pd, qd, rd, ad = s["pdot"], s["qdot"], s["rdot"], d(s["alpha"])
    al, be, vt = s["alpha"], s["beta"], s["vtas"]
    cx = (m * s["ax"] - thr * np.cos(tilt)) / qs
    cy = m * s["ay"] / qs
    cz = (m * s["az"] + thr * np.sin(tilt)) / qs
    cl = -cz * np.cos(al) + cx * np.sin(al)
    cd = -cx * np.cos(al) - cz * np.sin(al)
    c_roll = (ix * pd - ixz * (rd + p * q) + (iz - iy) * q * r) / (qs * ac.b)
    c_m = (iy * qd + (ix - iz) * p * r + ixz * (p**2 - r**2) - arm * thr) / (qs * ac.cbar)
    c_n = (iz * rd - ixz * (pd - q * r) + (iy - ix) * p * q) / (qs * ac.b)
    sl = slice(5, -5)
    # 1) the recorded 'as flown' coefficients are the measurement-equation ones
    for mine, key in ((cx, "CX"), (cy, "CY"), (cz, "CZ"), (cl, "CL"), (cd, "CD")):
        np.testing.assert_allclose(mine, s[key], rtol=1e-10, atol=1e-12)
    for mine, key in ((c_roll, "Cl"), (c_m, "Cm"), (c_n, "Cn")):
        np.testing.assert_allclose(mine, s[key], rtol=1e-9, atol=1e-12)
    # 2) they follow the linear model with the model's own derivatives
    hc, hb = ac.cbar / (2 * vt), ac.b / (2 * vt)
    de, da, dr = s["de"], s["da"], s["dr"]
    cl_model = a.CL0 + a.CLa * al + a.CLq * q * hc + a.CLadot * ad * hc + a.CLde * de
    cm_model = a.Cm0 + a.Cma * al + a.Cmq * q * hc + a.Cmadot * ad * hc + a.Cmde * de
    cn_model = (a.Cn0 + a.Cnb * be + a.Cnp * p * hb + a.Cnr * r * hb + a.Cnda * da
                + a.Cndr * dr)  # fmt: skip
    cl_roll_model = (a.Cl0 + a.Clb * be + a.Clp * p * hb + a.Clr * r * hb + a.Clda * da
                     + a.Cldr * dr)  # fmt: skip
    cy_model = (a.CY0 + a.CYb * be + a.CYp * p * hb + a.CYr * r * hb + a.CYda * da
                + a.CYdr * dr)  # fmt: skip
    assert np.abs(c_roll - cl_roll_model).max() < 1e-10
    assert np.abs(cy - cy_model).max() < 1e-10
    assert np.abs(cl - cl_model)[sl].max() < 1e-5
    assert np.abs(cd - (a.CD0 + a.k * cl_model**2))[sl].max() < 1e-5
    assert np.abs(c_m - cm_model)[sl].max() < 2e-5
    assert np.abs(c_n - cn_model)[sl].max() < 2e-5
    assert np.ptp(cl) > 0.05 and np.ptp(c_n) > 2e-3  # the data are excited


@pytest.mark.parametrize("name", ["ftdb-light", "ftdb-jet"])
def test_equation_error_fit_recovers_pitch_derivatives(name):
    ac, tp, res = _run(name)
    s, t = res.true, res.t
    a = ac.aero_for(tp.config)
    hc = ac.cbar / (2 * s["vtas"])
    ad = np.gradient(s["alpha"], t, edge_order=2)
    x = np.column_stack([np.ones_like(t), s["alpha"], s["q"] * hc, ad * hc, s["de"]])
    sl = slice(5, -5)
    theta, *_ = np.linalg.lstsq(x[sl], s["Cm"][sl], rcond=None)
    truth = np.array([a.Cm0, a.Cma, a.Cmq, a.Cmadot, a.Cmde])
    np.testing.assert_allclose(theta, truth, rtol=2e-3)
