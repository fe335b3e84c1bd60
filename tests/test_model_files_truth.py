"""Model files against data of known truth: a light airplane with the terms a real aircraft
needs (6-DOF simulation, ftdb.sim), a textbook longitudinal formulation and a dimensional
linear short period, each simulated from its own model file with seeded white noise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import fsolve

from analysis.estimation import (
    Maneuver,
    equation_error,
    load_model_file,
    output_error,
    simulate,
)
from analysis.estimation.synthetic import AIRCRAFT, actuator, multistep
from ftdb import sim
from tests.sim6dof import light_flight

LIGHT_SP = """
name = "light_short_period"
structure = "short_period"
outputs = ["alpha", "q", "az"]
inputs = ["de"]
[coefficients]
CL = {{ CL0 = "1", CLa = "alpha", CLq = "qhat", CLadot = "alphadot_hat", CLde = "de" }}
CD = {{ CD0 = "1" }}
Cm = {{ Cm0 = "1", Cma = "alpha", Cmq = "qhat", Cmadot = "alphadot_hat", Cmde = "de" }}
[parameters]
CLq = {{ status = "free", value = 4.0 }}
CLadot = {{ fixed = {CLadot} }}
Cmadot = {{ fixed = {Cmadot} }}
CD0 = {{ fixed = {CD0} }}
"""

LIGHT_LAT = """
name = "light_lateral"
structure = "lateral"
inputs = ["da", "dr"]
[coefficients]
CY = { CYb = "beta", CYp = "phat", CYr = "rhat", CYda = "da", CYdr = "dr" }
Cl = { Clb = "beta", Clp = "phat", Clr = "rhat", Clda = "da", Cldr = "dr" }
Cn = { Cnb = "beta", Cnp = "phat", Cnr = "rhat", Cnda = "da", Cndr = "dr" }
[parameters]
CYp = "free"
CYda = "free"
"""


def _file(tmp_path, name: str, text: str):
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return load_model_file(path)


def test_light_airplane_short_period_with_clq_and_clde_free(tmp_path):
    """CLq and CLde free (alpha-dot terms fixed at their true values, as predicted values
    would be): the primary derivatives within 5 % of the 6-DOF truth."""
    noise = {"alpha": np.radians(0.1), "q": np.radians(0.1), "az": 0.03}
    de = {"de": lambda t: sim.inputs.multistep(t, t0=2.0, dt=0.45, amplitude=0.03)}
    man, consts, aero = light_flight(de, 15.0, 1, noise)
    text = LIGHT_SP.format(CLadot=aero.CLadot, Cmadot=aero.Cmadot, CD0=aero.CD0)
    mf = _file(tmp_path, "light_sp", text)
    assert {"CLq", "CLde"} <= set(mf.model.free)
    res = output_error(mf.model, man, consts, bias_free=("q", "az"))
    for k in ("CLa", "CLde", "Cma", "Cmq", "Cmde"):
        assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k


def test_light_airplane_lateral_with_cyp_and_cyda_free(tmp_path):
    noise = {"beta": np.radians(0.1), "p": np.radians(0.1), "r": np.radians(0.1)}
    noise |= {"phi": np.radians(0.05), "ay": 0.03}
    cmd = {
        "da": lambda t: sim.inputs.multistep(t, t0=1.0, dt=0.5, amplitude=0.05),
        "dr": lambda t: sim.inputs.multistep(t, t0=7.0, dt=0.8, amplitude=0.05),
    }
    man, consts, aero = light_flight(cmd, 16.0, 2, noise)
    mf = _file(tmp_path, "light_lat", LIGHT_LAT)
    assert {"CYp", "CYda"} <= set(mf.model.free)
    res = output_error(mf.model, man, consts, bias_free=("beta", "ay"))
    for k in ("CYb", "CYr", "CYdr", "Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr"):
        assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k
    # CYda is 0 in the truth: within 2 standard errors of it
    assert abs(res.estimates["CYda"] - aero.CYda) < 2 * res.std_errors["CYda"]


TEXTBOOK = """
name = "textbook_longitudinal"
structure = "longitudinal"
outputs = ["vtas", "alpha", "theta", "q", "ax", "az"]
inputs = ["de"]
[normalization]
rates = "cbar/V0"
speed = "V/V0"
v0 = 55.0
[dynamic_pressure]
source = "constant"
density = 1.06
[thrust]
force = true
moment = {moment}
[constants]
g = 9.79
[coefficients]
CL = {{ CL0 = "1", CLa = "alpha", CLq = "qhat", CLde = "de", CLV = "Vhat" }}
CD = {{ CD0 = "1", CDa = "alpha", CDV = "Vhat" }}
Cm = {{ Cm0 = "1", Cma = "alpha", Cmq = "qhat", Cmde = "de", CmV = "Vhat" }}
[parameters]
CLq = {{ fixed = 4.0 }}
CL0 = {{ value = 0.2 }}
CLa = {{ value = 5.0 }}
Cma = {{ value = -0.5 }}
Cmq = {{ value = -10.0 }}
Cmde = {{ value = -1.0 }}
"""
TEXTBOOK_TRUTH = {
    "CL0": 0.12, "CLa": 4.6, "CLde": 0.36, "CLV": 0.18, "CD0": 0.035, "CDa": 0.25,
    "CDV": 0.012, "Cm0": 0.04, "Cma": -0.7, "Cmq": -12.0, "Cmde": -1.1, "CmV": 0.015,
}  # fmt: skip
# white measurement noise (1 sigma) of the simulated textbook data
TEXTBOOK_NOISE = {"vtas": 0.2, "alpha": np.radians(0.1), "theta": np.radians(0.1),
                  "q": np.radians(0.2), "ax": 0.05, "az": 0.05}  # fmt: skip


def _trim(model, consts, v: float) -> tuple[np.ndarray, float, float]:
    """States (V, alpha, theta, q), elevator [rad] and thrust [N] of level flight at v."""
    p = model.values() | TEXTBOOK_TRUTH

    def res(z):
        alpha, de, thrust = z
        u = {"de": de, "thrust": thrust, "vtas": v}
        u = model.input_signals({k: np.atleast_1d(float(x)) for k, x in u.items()}, n=1)
        u |= model.input_fn(u, consts)
        x = np.array([[v, alpha, alpha, 0.0]])
        return model.state_fn(x, u, p, consts)[0, [0, 1, 3]]

    alpha, de, thrust = fsolve(res, [0.05, -0.02, 1000.0])
    return np.array([v, alpha, alpha, 0.0]), float(de), float(thrust)


@pytest.fixture(scope="module")
def textbook(tmp_path_factory):
    """Textbook data: 40 s at 25 Hz, elevator 3211 then doublet, a thrust
    step of +400 N at 20 s; simulated from the file itself, noise TEXTBOOK_NOISE, no biases."""
    tmp = tmp_path_factory.mktemp("textbook")
    mf = _file(tmp, "textbook", TEXTBOOK.format(moment="true"))
    # no g among the constants: the file's local g (9.79) applies
    consts = {k: v for k, v in AIRCRAFT.as_dict().items() if k != "g"}
    consts |= {"thrust_arm": 0.3, "thrust_tilt": 0.03}
    x0, de0, t0 = _trim(mf.model, consts, 55.0)
    t = np.arange(0.0, 40.0, 0.04)
    cmd = multistep(t, 2.0, 0.6, np.radians(2.0)) + multistep(t, 24.0, 3.0, np.radians(1.5),
                                                               (1, -1))  # fmt: skip
    sig = {"de": de0 + actuator(cmd, 0.04, 0.05), "thrust": t0 + 400.0 * (t >= 20.0),
           "vtas": np.full(t.size, 55.0)}  # fmt: skip
    xs, ys = simulate(mf.model, Maneuver(t, sig), consts, values=TEXTBOOK_TRUTH, x0=x0)
    rng = np.random.default_rng(21)
    for j, o in enumerate(mf.model.outputs):
        sig[o] = ys[:, j] + TEXTBOOK_NOISE[o] * rng.standard_normal(t.size)
    return Maneuver(t, sig, "textbook"), consts, tmp


def test_textbook_longitudinal_within_two_standard_errors(textbook):
    man, consts, tmp = textbook
    mf = _file(tmp, "textbook", TEXTBOOK.format(moment="true"))
    assert {"thrust_arm", "thrust_tilt", "g"} <= set(mf.model.constants)
    assert mf.model.constant_defaults["g"] == 9.79
    res = output_error(mf.model, man, consts, bias_free=False)
    assert set(mf.model.free) == set(TEXTBOOK_TRUTH)
    for k, v in TEXTBOOK_TRUTH.items():
        assert abs(res.estimates[k] - v) < 2 * res.std_errors[k], k
    # the thrust moment matters: without it Cm0 is off by many standard errors
    no_moment = _file(tmp, "textbook_nm", TEXTBOOK.format(moment="false")).model
    res = output_error(no_moment, man, consts, bias_free=False)
    assert abs(res.estimates["Cm0"] - TEXTBOOK_TRUTH["Cm0"]) > 5 * res.std_errors["Cm0"]


LINEAR_SP = """
name = "sp_dimensional"
structure = "linear"
states = ["alpha", "q"]
inputs = ["de"]
[matrices]
A = [["Za", "1 + Zq"], ["Ma", "Mq"]]
B = [["Zde"], ["Mde"]]
F0 = ["Z0", "M0"]
[parameters]
Za = { value = -1.0, unit = "1/s" }
Mq = { value = -2.0, unit = "1/s" }
Ma = { value = -5.0, unit = "1/s^2" }
Mde = { value = -5.0, unit = "1/s^2" }
"""
LINEAR_TRUTH = {"Za": -1.2, "Zq": -0.05, "Zde": -0.15, "Z0": 0.01,
                "Ma": -8.0, "Mq": -2.5, "Mde": -12.0, "M0": 0.12}  # fmt: skip
LINEAR_NOISE = {"alpha": np.radians(0.1), "q": np.radians(0.2)}  # white, 1 sigma


def test_linear_short_period_with_constant_terms_pooled(tmp_path):
    mf = _file(tmp_path, "sp_dim", LINEAR_SP)
    model = mf.model
    assert set(model.free) == set(LINEAR_TRUTH)
    assert model.constants == ()
    # the equation-error form of alpha' has Zq (from "1 + Zq") and Z0 as terms
    reg = {r.name: r for r in model.regressions}
    assert set(reg["alphadot"].regressors) == {"Za", "Zq", "Zde", "Z0"}
    # seeded: all 8 parameters fall within 2 standard errors for about 70 % of seeds
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 10.0, 0.02)
    mans = []
    for k, (cmd, x0) in enumerate([
        (multistep(t, 1.0, 0.4, np.radians(2.0)), (0.01, 0.0)),
        (multistep(t, 1.0, 1.0, np.radians(-1.5), (1, -1)), (0.02, 0.01)),
    ]):  # fmt: skip
        sig = {"de": actuator(cmd, 0.02, 0.05)}
        xs, ys = simulate(model, Maneuver(t, sig), values=LINEAR_TRUTH, x0=x0)
        for j, o in enumerate(model.outputs):
            sig[o] = ys[:, j] + LINEAR_NOISE[o] * rng.standard_normal(t.size)
        mans.append(Maneuver(t, sig, f"m{k}"))
    # output biases stay fixed: a constant state shift d trades F0 against A d and biases
    res = output_error(model, mans, bias_free=False)
    assert len(res.maneuvers) == 2
    for k, v in LINEAR_TRUTH.items():
        assert abs(res.estimates[k] - v) < 2 * res.std_errors[k], k
    ee = equation_error(model, mans)
    for k in ("Ma", "Mq", "Mde"):
        assert ee.estimates[k] == pytest.approx(LINEAR_TRUTH[k], rel=0.05), k
