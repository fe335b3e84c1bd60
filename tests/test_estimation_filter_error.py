"""Filter error (turbulence) and stabilised output error (unstable aircraft) against known
truth (Jategaonkar 2015, ch. 5 and section 9.x; Klein & Morelli 2006, ch. 8).

The turbulent maneuver: 14 s of the short-period 3211 flown through a first-order gust angle
alpha_g (std 0.5 deg, correlation time T = 0.5 s) with the sensor noise of SP_NOISE. With the
air-relative angle of attack as the state, the gust enters the alpha equation only, as
d(alpha_g)/dt, whose white part has the intensity sigma_g sqrt(2 / T) [rad / sqrt(s)]."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import EstimationError, output_error
from analysis.estimation.filter_error import filter_error
from analysis.estimation.kalman import steady_gain
from analysis.estimation.stabilized import stabilized_output_error
from analysis.estimation.synthetic import (
    AIRCRAFT,
    SHORT_PERIOD_TRUTH,
    SP_NOISE,
    short_period_maneuver,
    turbulent_short_period_maneuver,
)

MOMENT = ("Cma", "Cmq", "Cmde")
BIAS = ("q", "az")  # the alpha bias goes into CL0 and Cm0 (both not compared with truth)
GUST, CORR_TIME = np.radians(0.5), 0.5
GUST_INTENSITY = GUST * np.sqrt(2.0 / CORR_TIME)  # white part of d(alpha_g)/dt


@pytest.fixture(scope="module")
def turbulent():
    man, model, truth = turbulent_short_period_maneuver(
        np.random.default_rng(4), duration=14.0, gust_alpha=GUST, corr_time=CORR_TIME
    )
    fe = filter_error(model, man, AIRCRAFT, bias_free=BIAS)
    oe = output_error(model, man, AIRCRAFT, bias_free=BIAS)
    return fe, oe, truth, man, model


@pytest.fixture(scope="module")
def calm():
    man, model, truth = short_period_maneuver(np.random.default_rng(3), duration=14.0)
    fe = filter_error(model, man, AIRCRAFT, bias_free=BIAS)
    oe = output_error(model, man, AIRCRAFT, bias_free=BIAS)
    return fe, oe, truth


def test_steady_gain_of_a_measured_random_walk():
    """x' = w (intensity f), z = x + noise: P = f sqrt(R dt), K = P / R (J eq. 5.31)."""
    f, r, dt = 0.02, 4e-6, 0.02
    g = steady_gain(np.zeros((1, 1)), np.ones((1, 1)), np.array([f]), np.array([[r]]), dt)
    assert g.p[0, 0] == pytest.approx(f * np.sqrt(r * dt), rel=1e-9)
    assert g.k[0, 0] == pytest.approx(f * np.sqrt(r * dt) / r, rel=1e-9)
    assert g.kc_diag[0] == pytest.approx(g.k[0, 0], rel=1e-12)


@pytest.mark.slow
def test_moment_derivatives_within_two_standard_errors_in_turbulence(turbulent):
    fe, oe, truth = turbulent[:3]
    assert fe.converged
    for k in MOMENT:
        assert abs(fe.estimates[k] - truth[k]) < 2.0 * fe.std_errors[k], k
    # output error on the same data is biased by the turbulence (the worst moment derivative
    # several of its standard errors off, Cmq in this realisation)
    worst = max(abs(oe.estimates[k] - truth[k]) / oe.std_errors[k] for k in MOMENT)
    assert worst > 3.0
    assert fe.gain.shape == (2, 3)


@pytest.mark.slow
def test_noise_estimates_in_turbulence(turbulent):
    """Measurement noise: alpha and q within 20 % of the simulated sensor noise; az within 60 %
    (its innovation is almost all turbulence response: C P C' is ~30 x G G' for az, so G G' is
    the small difference of two large numbers). Process noise: alpha within 20 % of the gust
    intensity, q (no gust term) below 5 % of it."""
    fe = turbulent[0]
    for out, tol in (("alpha", 0.2), ("q", 0.2), ("az", 0.6)):
        assert fe.measurement_noise_std[out] == pytest.approx(SP_NOISE[out], rel=tol), out
    assert fe.process_noise["alpha"] == pytest.approx(GUST_INTENSITY, rel=0.2)
    assert fe.process_noise["q"] < 0.05 * GUST_INTENSITY
    assert fe.process_noise_std_errors["alpha"] < 0.2 * fe.process_noise["alpha"]
    r = fe.innovation_covariance
    assert np.all(np.diag(r) > np.diag(fe.measurement_noise))  # R = C P C' + G G'


@pytest.mark.slow
def test_calm_air_gives_no_process_noise_and_the_output_error_estimates(calm, turbulent):
    fe, oe, truth = calm
    assert fe.converged
    assert fe.process_noise["alpha"] < 0.05 * turbulent[0].process_noise["alpha"]
    assert fe.process_noise["q"] < 0.05 * GUST_INTENSITY
    for k in fe.names:
        assert abs(fe.estimates[k] - oe.estimates[k]) < oe.std_errors[k], k
    for out in ("alpha", "q", "az"):
        assert fe.measurement_noise_std[out] == pytest.approx(SP_NOISE[out], rel=0.15), out


@pytest.mark.slow
def test_known_measurement_noise(turbulent):
    """G G' given: the gain from the discrete Riccati equation, f and the parameters by Fisher
    scoring on L with B(theta) = C P C' + G G'."""
    truth, man, model = turbulent[2:]
    gg = np.diag([SP_NOISE[o] ** 2 for o in model.outputs])
    fe = filter_error(model, man, AIRCRAFT, bias_free=BIAS, measurement_noise_cov=gg)
    assert fe.converged
    for k in MOMENT:
        assert abs(fe.estimates[k] - truth[k]) < 2.0 * fe.std_errors[k], k
    assert fe.process_noise["alpha"] == pytest.approx(GUST_INTENSITY, rel=0.2)
    assert np.array_equal(fe.measurement_noise, gg)
    assert np.all(np.diag(fe.innovation_covariance) > np.diag(gg))


def test_bad_noise_arguments_are_refused_in_one_line():
    man, model, _ = short_period_maneuver(duration=4.0)
    with pytest.raises(EstimationError, match=r"give a \(3, 3\) matrix"):
        filter_error(model, man, AIRCRAFT, measurement_noise_cov=np.eye(2))
    with pytest.raises(EstimationError, match="not states"):
        filter_error(model, man, AIRCRAFT, process_noise_start={"theta": 0.01})


def test_stabilized_output_error_on_unstable_aircraft():
    truth = dict(SHORT_PERIOD_TRUTH, Cma=0.5, Cmq=-8.0)  # statically unstable, lambda ~ +0.7/s
    man, model, _ = short_period_maneuver(
        truth=truth, duration=10.0, noise_scale=0.0, amplitude=np.radians(0.5)
    )
    start = dict(truth, Cma=0.8)
    with pytest.raises(EstimationError):
        output_error(model, man, AIRCRAFT, bias_free=False, start=start)
    res = stabilized_output_error(model, man, AIRCRAFT, gain=5.0, bias_free=False, start=start)
    assert res.method == "stabilized_output_error"
    for k, v in truth.items():
        assert res.estimates[k] == pytest.approx(v, rel=1e-3), k
    with pytest.raises(EstimationError, match="gains"):
        stabilized_output_error(model, man, AIRCRAFT, gain=[1.0, 2.0, 3.0])


@pytest.mark.slow
def test_filter_error_lateral_in_turbulence():
    """6-DOF jet (ftdb.sim, 6000 m, 190 m/s) in Dryden turbulence of 1 m/s, aileron then rudder
    doublet, demo sensor noise: the estimate converges, L ends below its start, the primary
    derivatives are within 6 % of truth and the measurement-noise estimates of the rates
    within 30 % of the simulated sensor noise."""
    sim = pytest.importorskip("ftdb.sim")
    from analysis.estimation import AircraftConstants, lateral
    from ftdb.sim.sensors import ChannelError, SensorModel, demo_errors

    ac = sim.get_aircraft("ftdb-jet")
    tp = sim.trim(ac, altitude=6000.0, vtas=190.0)
    dbl = sim.inputs.doublet
    cmd = {"da": lambda t: dbl(t, t0=1.0, dt=1.5, amplitude=np.radians(1.0)),
           "dr": lambda t: dbl(t, t0=8.0, dt=1.0, amplitude=np.radians(2.0))}  # fmt: skip
    errors = {k: ChannelError(noise=e.noise) for k, e in demo_errors().items()}
    res = sim.simulate(ac, tp, duration=16.0, inputs=cmd, dt=0.005, rate=50.0, seed=5,
                       turbulence=1.0, sensors=SensorModel(errors=errors))  # fmt: skip
    _, m = res.measured["fast"]
    sig = {k: np.asarray(m[k], float) for k in ("p", "r", "phi", "theta", "ay", "da", "dr",
                                                  "vtas", "q")}  # fmt: skip
    sig["beta"], sig["alpha"] = np.asarray(m["beta_vane"]), np.asarray(m["alpha_vane"])
    sig["qbar"] = np.asarray(res.true["qbar"], float)
    from analysis.estimation import Maneuver

    g, i = res.truth["geometry"], res.truth["inertia"]
    consts = AircraftConstants(s=g["s"], b=g["b"], cbar=g["cbar"], mass=tp.mass, ix=i["ix"],
                               iy=i["iy"], iz=i["iz"], ixz=i["ixz"])  # fmt: skip
    aero = ac.aero_for("clean")
    model = lateral(absent=("CYp", "CYda", "CY0")).with_parameters(fixed={"CYp": aero.CYp})
    fe = filter_error(model, Maneuver(res.t, sig, "turb"), consts, bias_free=("beta", "ay"))
    assert fe.converged
    assert fe.history[-1][0] < fe.history[0][0]
    for k in ("p", "r", "phi", "ay"):
        assert fe.measurement_noise_std[k] == pytest.approx(errors[k].noise, rel=0.3), k
    for k in ("Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr"):
        assert fe.estimates[k] == pytest.approx(getattr(aero, k), rel=0.06), k
