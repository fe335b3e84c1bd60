"""Modal characteristics and MIL-F-8785C levels (tables cited in analysis/modal.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.estimation import EstimationError, lateral, short_period
from analysis.estimation.synthetic import AIRCRAFT, LATERAL_TRUTH, SHORT_PERIOD_TRUTH
from analysis.modal import (
    cap_level,
    dutch_roll_level,
    lateral_modes,
    linearize,
    longitudinal_modes,
    modes_from_estimates,
    roll_mode_level,
    short_period_damping_level,
    spiral_level,
)

QBAR = 0.5 * 1.1 * 53.0**2


def _second_order(wn: float, zeta: float) -> np.ndarray:
    return np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]])


def test_second_order_modes_recovered():
    m = longitudinal_modes(_second_order(3.0, 0.5), qbar=QBAR, cla=4.6, aircraft=AIRCRAFT)
    assert m.short_period.omega_n == pytest.approx(3.0)
    assert m.short_period.zeta == pytest.approx(0.5)
    n_alpha = QBAR * AIRCRAFT.s * 4.6 / (AIRCRAFT.mass * 9.80665)
    assert m.n_alpha == pytest.approx(n_alpha)
    assert m.cap == pytest.approx(9.0 / n_alpha)
    # overdamped: two real roots
    over = longitudinal_modes(_second_order(2.0, 1.5), qbar=QBAR, cla=4.6, aircraft=AIRCRAFT)
    assert over.short_period.zeta == pytest.approx(1.5)
    assert over.short_period.omega_n == pytest.approx(2.0)


def test_short_period_of_model_matches_analytic_approximation():
    """Short-period approximation (Klein & Morelli 2006, section 3.x): with Z_alpha, M_alpha,
    M_q from the derivatives, omega^2 = Z_alpha M_q - M_alpha, 2 zeta omega = -(Z_alpha + M_q)
    (alpha' = Z_alpha alpha + q, CLq = 0)."""
    t = SHORT_PERIOD_TRUTH
    v = 53.0
    a = AIRCRAFT
    za = -QBAR * a.s * t["CLa"] / (a.mass * v)
    ma = QBAR * a.s * a.cbar * t["Cma"] / a.iy
    mq = QBAR * a.s * a.cbar * t["Cmq"] * a.cbar / (2 * v) / a.iy
    wn = math.sqrt(za * mq - ma)
    zeta = -(za + mq) / (2 * wn)
    m = modes_from_estimates(
        short_period(gravity="level"), t, AIRCRAFT, inputs={"qbar": QBAR, "vtas": v, "de": 0.0}
    )
    assert m.short_period.omega_n == pytest.approx(wn, rel=1e-4)
    assert m.short_period.zeta == pytest.approx(zeta, rel=1e-4)
    assert m.levels == {"short_period_damping": 1, "cap": 1}


def test_lateral_modes_of_model():
    inputs = {"qbar": QBAR, "vtas": 53.0, "da": 0.0, "dr": 0.0, "alpha": 0.05, "theta": 0.05}
    m = modes_from_estimates(lateral(), LATERAL_TRUTH, AIRCRAFT, inputs=inputs, hq_class="I")
    assert 1.0 < m.dutch_roll.omega_n < 4.0 and 0.05 < m.dutch_roll.zeta < 0.5
    assert 0.05 < m.roll.time_constant < 1.0
    assert m.levels["roll_mode"] == 1
    # roll subsidence approximation tau ~ -1/L_p, L_p = qbar S b^2 Clp / (2 V Ix)
    lp = QBAR * AIRCRAFT.s * AIRCRAFT.b**2 * LATERAL_TRUTH["Clp"] / (2 * 53.0 * AIRCRAFT.ix)
    assert m.roll.time_constant == pytest.approx(-1 / lp, rel=0.15)
    a = linearize(lateral(), LATERAL_TRUTH, AIRCRAFT, inputs=inputs)
    assert a.shape == (4, 4)
    assert a[3, 1] == pytest.approx(1.0)  # phi' = p + ...


def test_mil_f_8785c_levels():
    # Table IV short-period damping
    assert short_period_damping_level(0.5, "A") == 1
    assert short_period_damping_level(0.3, "A") == 2
    assert short_period_damping_level(0.3, "B") == 1
    assert short_period_damping_level(0.2, "A") == 3
    assert short_period_damping_level(0.1, "C") == 4
    # CAP, Figures 1-3
    assert cap_level(1.0, "A") == 1
    assert cap_level(0.2, "A") == 2
    assert cap_level(0.1, "B") == 1
    assert cap_level(20.0, "C") == 3
    # Table VI Dutch roll
    assert dutch_roll_level(0.2, 2.0, "IV", "A") == 1
    assert dutch_roll_level(0.1, 2.0, "IV", "A") == 2
    assert dutch_roll_level(0.1, 2.0, "II", "B") == 1
    assert dutch_roll_level(0.01, 2.0, "I", "A") == 3
    # Table VII roll mode, Table VIII spiral
    assert roll_mode_level(0.8, "I", "A") == 1
    assert roll_mode_level(1.2, "I", "A") == 2
    assert roll_mode_level(1.2, "III", "A") == 1
    assert spiral_level(15.0, "I", "A") == 1
    assert spiral_level(15.0, "II", "A") == 2
    assert spiral_level(math.inf, "I", "C") == 1
    with pytest.raises(EstimationError, match="class"):
        roll_mode_level(1.0, "V", "A")


def test_lateral_modes_reject_wrong_structure():
    with pytest.raises(EstimationError):
        lateral_modes(np.diag([-1.0, -2.0, -3.0, -4.0]))
