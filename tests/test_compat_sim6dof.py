"""Compatibility check on the project's nonlinear 6-DOF simulation (ftdb.sim) as known truth.

The simulation flies the light aircraft through elevator, aileron, rudder and throttle inputs
in a constant wind; its SensorModel injects biases, scale factors and white noise (on inputs
and outputs alike) at the vane and accelerometer positions and records them exactly. Criteria
as in Klein & Morelli 2006, ch. 10 and Jategaonkar 2015, ch. 10: each injected error within
3 standard errors, the larger ones (at least half their default limit) within 10 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ingest.compatibility import CompatibilityConfig, SensorGeometry, reconstruct
from ingest.compatibility.config import default_max_bias, default_max_scale_error
from tests.ingest_fixtures import COMPAT_PARAM_SOURCE

sim = pytest.importorskip("ftdb.sim")

DEG = math.pi / 180.0
WIND = (4.0, -3.0, 0.0)


def _sensor_model():
    """The demo sensors with several errors enlarged to the size a check must catch."""
    base = sim.demo_sensors("ftdb-light")
    errors = dict(base.errors)
    ce = sim.ChannelError
    errors["alpha_vane"] = ce(bias=1.5 * DEG, scale=1.10, noise=0.05 * DEG)
    errors["az"] = ce(bias=0.2, noise=0.03)
    errors["q"] = ce(bias=0.3 * DEG, noise=0.05 * DEG)
    return sim.SensorModel(
        errors=errors,
        alpha_vane_position=base.alpha_vane_position,
        beta_vane_position=base.beta_vane_position,
        accel_position=base.accel_position,
    )


@pytest.fixture(scope="module")
def flight():
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    inp = sim.inputs
    inputs = {
        "de": lambda t: (
            inp.multistep(t, t0=2.0, dt=0.5, amplitude=0.03)
            + inp.doublet(t, t0=40.0, dt=1.0, amplitude=0.02)
        ),
        "da": lambda t: (
            inp.doublet(t, t0=12.0, dt=1.5, amplitude=0.08)
            + inp.doublet(t, t0=45.0, dt=1.0, amplitude=-0.06)
        ),
        "dr": lambda t: inp.doublet(t, t0=22.0, dt=1.5, amplitude=0.08),
        "throttle": lambda t: inp.pulse(t, t0=28.0, width=8.0, amplitude=0.25),
    }
    sensors = _sensor_model()
    res = sim.simulate(ac, tp, duration=60.0, inputs=inputs, sensors=sensors, seed=3, wind=WIND)
    tf, fast = res.measured["fast"]
    tg, gps = res.measured["gps"]
    names = ("ax", "ay", "az", "p", "q", "r", "alpha_vane", "beta_vane", "vtas", "phi",
             "theta", "psi", "h")  # fmt: skip
    channels = {k: fast[k] for k in names}
    idx = np.searchsorted(tf, tg)
    for k in ("vn", "ve", "vd"):  # 10-Hz GNSS velocities, NaN between their samples
        a = np.full(len(tf), np.nan)
        a[idx] = gps[k]
        channels[k] = a
    geometry = SensorGeometry(
        alpha_vane=sensors.alpha_vane_position,
        beta_vane=sensors.beta_vane_position,
        accelerometer=sensors.accel_position,
    )
    return tf, channels, geometry, sensors


def _truth(sensors, name: str) -> float:
    channel, attr = COMPAT_PARAM_SOURCE[name]
    return float(getattr(sensors.error(channel), attr))


def test_full_model_recovers_every_injected_error(flight):
    t, channels, geometry, sensors = flight
    result = reconstruct(
        t, channels, config=CompatibilityConfig(geometry=geometry, attitude_biases=True)
    )
    assert result.converged
    limits = {"bias": default_max_bias(), "scale": default_max_scale_error()}
    large = []
    for name in COMPAT_PARAM_SOURCE:
        true = _truth(sensors, name)
        est = result.parameter(name)
        assert abs(est.value - true) < 3.0 * est.std_error, (name, est.value, true, est.std_error)
        kind = name.rsplit("_", 1)[1]
        nominal = 1.0 if kind == "scale" else 0.0
        if abs(true - nominal) >= 0.5 * limits[kind][name.rsplit("_", 1)[0]]:
            large.append(name)
            assert abs(est.value - true) < 0.1 * abs(true - nominal), (name, est.value, true)
    assert set(large) == {"alpha_bias", "alpha_scale", "az_bias", "q_bias"}
    for axis, true in zip("ned", WIND, strict=True):
        est = result.parameter(f"wind_{axis}")
        assert abs(est.value - true) < 3.0 * est.std_error and abs(est.value - true) < 0.5
    # Above half their limits, below the limits: alpha-vane bias 1.5 deg (limit 2 deg), scale
    # 1.10 (limit 0.15), az bias 0.2 m/s^2 (0.3), q bias 0.3 deg/s (0.57 deg/s).
    assert result.verdict == "warn"
    warned = {c.name for c in result.checks if c.verdict != "pass"}
    assert warned == {"alpha_bias", "alpha_scale", "az_bias", "q_bias"}


def test_attitude_biases_left_out_are_absorbed_by_the_accelerometer_biases(flight):
    """Without attitude biases in the model, a pitch-attitude bias b_theta looks like an ax
    bias of -g cos(theta) b_theta and a bank bias b_phi like an ay bias of +g cos(theta) b_phi
    (from the u' and v' equations, docs/domain.md section 4)."""
    t, channels, geometry, sensors = flight
    result = reconstruct(t, channels, config=CompatibilityConfig(geometry=geometry))
    g, theta = 9.80665, float(np.nanmean(channels["theta"]))
    expect_ax = _truth(sensors, "ax_bias") - g * math.cos(theta) * _truth(sensors, "theta_bias")
    expect_ay = _truth(sensors, "ay_bias") + g * math.cos(theta) * _truth(sensors, "phi_bias")
    for name, expect in (("ax_bias", expect_ax), ("ay_bias", expect_ay)):
        est = result.parameter(name)
        assert abs(est.value - expect) < 3.0 * est.std_error + 2e-3, (name, est.value, expect)
        # ... and differ clearly from the injected value alone.
        assert abs(est.value - _truth(sensors, name)) > 0.01


def test_model_reproduces_the_6dof_simulation():
    """Ideal sensors at the CG: the kinematic model fed with the simulation's sampled rates
    and accelerations and its true initial state follows the simulated outputs (RK4 at 200 Hz
    on the full nonlinear dynamics) far below sensor noise."""
    from ingest.compatibility.corrections import smoothed_derivative
    from ingest.compatibility.kinematics import SegmentData, simulate, wrap_angle
    from ingest.compatibility.parameters import PARAMETERS

    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    inp = sim.inputs
    inputs = {
        "da": lambda t: inp.doublet(t, t0=3.0, dt=1.5, amplitude=0.08),
        "de": lambda t: inp.multistep(t, t0=8.0, dt=0.5, amplitude=0.03),
        "dr": lambda t: inp.doublet(t, t0=14.0, dt=1.5, amplitude=0.08),
    }
    res = sim.simulate(ac, tp, duration=20.0, inputs=inputs, sensors=sim.SensorModel.ideal(),
                       wind=WIND)  # fmt: skip
    t, fast = res.measured["fast"]
    tr = res.true
    rates = np.column_stack([fast[c] for c in "pqr"])
    outputs = {c: fast[c] for c in ("vtas", "phi", "theta", "psi", "h")}
    outputs["alpha"], outputs["beta"] = fast["alpha_vane"], fast["beta_vane"]
    seg = SegmentData(
        t=t, accel=np.column_stack([fast[c] for c in ("ax", "ay", "az")]), rates=rates,
        rates_dot=smoothed_derivative(t, rates), outputs=outputs,
    )  # fmt: skip
    par = {n: np.array([s.nominal]) for n, s in PARAMETERS.items()}
    start = {"u0": tr["u_air"][0], "v0": tr["v_air"][0], "w0": tr["w_air"][0],
             "phi0": tr["phi"][0], "theta0": tr["theta"][0], "psi0": tr["psi"][0],
             "h0": tr["h"][0], "wind_n": WIND[0], "wind_e": WIND[1], "wind_d": WIND[2]}  # fmt: skip
    par.update({k: np.array([float(v)]) for k, v in start.items()})
    y = simulate(seg, par, geometry=SensorGeometry(), gravity=9.80665)
    assert np.ptp(outputs["phi"]) > 0.3  # the maneuver rolls
    for name, tol in (("phi", 5e-5), ("theta", 5e-5), ("psi", 5e-5), ("alpha", 5e-5),
                      ("beta", 5e-5), ("vtas", 2e-4), ("h", 5e-3)):  # fmt: skip
        d = y[name][0] - outputs[name]
        if name == "psi":
            d = wrap_angle(d)
        assert np.max(np.abs(d)) < tol, (name, np.max(np.abs(d)))


def test_gyro_bias_errors_are_the_exact_scatter_of_the_gyro_noise(flight, monkeypatch):
    """On the 6-DOF flight the gyro-bias standard errors are almost all input-noise share (the
    plain Cramér-Rao bound is about 1/25 of them). The estimates move with added gyro noise
    as their linear response by the adjoint (``kinematics.input_noise_gradients``) says, to
    2 %, and each reported standard error is the simulation's true gyro noise times the norm
    of that response, within 4 % (the share the estimator adds, with the noise level it
    estimates from the data). So a Monte-Carlo scatter far from the reported standard error
    over a few seeds (benchmarks/compat.py, seeds 0..29: q_bias 0.57) is their noise draws."""
    import ingest.compatibility.estimator as estimator

    t, channels, geometry, sensors = flight
    seen = {}
    gradients = estimator.input_noise_gradients
    share = estimator._input_noise_covariance

    def keep_gradients(*args, **kwargs):
        out = gradients(*args, **kwargs)
        seen["rates"] = out[1]  # (P, 3, N)
        return out

    def keep_inverse(prob, x, rvar, minv, *args):
        seen["minv"], seen["labels"] = minv, prob.labels()
        return share(prob, x, rvar, minv, *args)

    monkeypatch.setattr(estimator, "input_noise_gradients", keep_gradients)
    monkeypatch.setattr(estimator, "_input_noise_covariance", keep_inverse)
    config = CompatibilityConfig(geometry=geometry, attitude_biases=True)
    base = reconstruct(t, channels, config=config)
    names = ("p_bias", "q_bias", "r_bias")
    # d estimate / d measured rate sample, (3 parameters, 3 axes, N)
    rows = np.array([seen["minv"][seen["labels"].index(n)] for n in names])
    response = -np.einsum("ip,pjn->ijn", rows, seen["rates"])
    plain = reconstruct(
        t, channels, config=CompatibilityConfig(geometry=geometry, attitude_biases=True,
                                                input_noise_draws=0)
    )  # fmt: skip
    for i, name in enumerate(names):
        se = base.parameter(name).std_error
        assert plain.parameter(name).std_error < 0.1 * se, name
        sigma = np.array([sensors.error(c).noise for c in "pqr"])
        exact = float(np.sqrt(np.sum((sigma[:, None] * response[i]) ** 2)))
        assert abs(se / exact - 1.0) < 0.04, (name, se, exact)
    rng = np.random.default_rng(11)
    for _ in range(2):
        noise = rng.standard_normal((len(t), 3)) * 0.05 * DEG
        moved = dict(channels)
        for j, c in enumerate("pqr"):
            moved[c] = channels[c] + noise[:, j]
        fit = reconstruct(t, moved, config=config)
        sizes = []
        for i, name in enumerate(names):
            change = fit.parameter(name).value - base.parameter(name).value
            predicted = float(np.sum(response[i] * noise.T))
            se = base.parameter(name).std_error
            sizes.append(abs(predicted) / se)
            # as predicted, to 2 % (second-order terms: the attitude is not linear in them)
            tol = 0.02 * max(se, abs(predicted))
            assert abs(change - predicted) < tol, (name, change, predicted, se)
        assert max(sizes) > 0.3  # the noise does move the estimates
