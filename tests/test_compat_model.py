"""Kinematic model of the flight-path reconstruction against an independent integration.

Truth: the Euler-angle and altitude equations of docs/domain.md section 4 integrated by scipy's
DOP853 with analytic body rates and velocities (``ingest.compatibility.synthetic``); the model
integrates the same equations from the sampled inputs by quaternion increments and trapezoidal
quadrature (Klein & Morelli 2006, ch. 10; Jategaonkar 2015, ch. 10).
"""

from __future__ import annotations

import numpy as np
import pytest

from ingest.compatibility import SensorGeometry, apply_corrections
from ingest.compatibility.corrections import smoothed_derivative
from ingest.compatibility.kinematics import (
    SegmentData,
    _attitude,
    _interval_integrals,
    _interval_integrals_adjoint,
    _prefix_product,
    _qmul,
    input_noise_gradients,
    simulate,
    simulate_tangent,
    wrap_angle,
)
from ingest.compatibility.parameters import PARAMETERS
from ingest.compatibility.synthetic import kinematic_flight

G = 9.80665
GEO = SensorGeometry(
    alpha_vane=(4.0, 0.5, -0.3),
    beta_vane=(4.0, 0.0, -0.5),
    accelerometer=(0.5, 0.2, 0.1),
    pitot=(4.5, 0.0, -0.2),
    gps_antenna=(1.0, 0.3, -1.2),
)
OUTPUT_NOISE_OFF = {c: 0.0 for c in ("alpha", "beta", "vtas", "phi", "theta", "psi", "h")} | {
    c: 0.0 for c in ("vn", "ve", "vd")
}


def _segment(flight) -> SegmentData:
    m = flight.measured
    rates = np.column_stack([m["p"], m["q"], m["r"]])
    outs = {k: m[k] for k in ("vtas", "phi", "theta", "psi", "h", "vn", "ve", "vd")}
    outs["alpha"], outs["beta"] = m["alpha_vane"], m["beta_vane"]
    return SegmentData(
        t=flight.t,
        accel=np.column_stack([m["ax"], m["ay"], m["az"]]),
        rates=rates,
        rates_dot=smoothed_derivative(flight.t, rates),
        outputs=outs,
    )


def _true_params(flight, wind) -> dict[str, np.ndarray]:
    tr = flight.true
    v, a, b = tr["vtas"][0], tr["alpha"][0], tr["beta"][0]
    par = {n: np.array([s.nominal]) for n, s in PARAMETERS.items()}
    par.update(
        u0=np.array([v * np.cos(a) * np.cos(b)]),
        v0=np.array([v * np.sin(b)]),
        w0=np.array([v * np.sin(a) * np.cos(b)]),
        phi0=np.array([tr["phi"][0]]),
        theta0=np.array([tr["theta"][0]]),
        psi0=np.array([tr["psi"][0]]),
        h0=np.array([tr["h"][0]]),
        wind_n=np.array([wind[0]]),
        wind_e=np.array([wind[1]]),
        wind_d=np.array([wind[2]]),
    )
    return par


def test_model_reproduces_independent_integration():
    """Noise-free sensors at lever arms, with wind: the model with the true parameters must
    reproduce every output far below realistic sensor noise (0.05 deg, 0.3 m/s, 1 m). The
    fourth-order interval integrals leave about 1e-9 rad in attitude; the rest (2e-6 rad,
    2e-4 m/s) is the smoothed rate derivative in the accelerometer lever-arm term."""
    wind = (6.0, -3.0, 0.5)
    flight = kinematic_flight(noise=OUTPUT_NOISE_OFF, geometry=GEO, wind=wind, seed=3)
    seg = _segment(flight)
    y = simulate(seg, _true_params(flight, wind), geometry=GEO, gravity=9.80665)
    tol = {"alpha": 5e-6, "beta": 5e-6, "phi": 1e-6, "theta": 1e-6, "psi": 1e-6,
           "vtas": 5e-4, "h": 5e-3, "vn": 5e-4, "ve": 5e-4, "vd": 5e-4}  # fmt: skip
    for name, limit in tol.items():
        d = y[name][0] - seg.outputs[name]
        if name == "psi":
            d = wrap_angle(d)
        assert np.max(np.abs(d)) < limit, name
    # The maneuver really moves: errors above are small against the excursions.
    assert np.ptp(seg.outputs["phi"]) > 0.5 and np.ptp(seg.outputs["vtas"]) > 10.0


def test_lever_arm_terms_matter():
    """Dropping the lever arms from the model must produce errors far above those tolerances
    (so the test above really checks the vane, accelerometer, pitot and antenna terms)."""
    flight = kinematic_flight(noise=OUTPUT_NOISE_OFF, geometry=GEO, seed=3)
    seg = _segment(flight)
    y = simulate(seg, _true_params(flight, (0, 0, 0)), geometry=SensorGeometry(), gravity=9.80665)
    assert np.max(np.abs(y["alpha"][0] - seg.outputs["alpha"])) > 1e-3
    assert np.max(np.abs(y["vtas"][0] - seg.outputs["vtas"])) > 1e-2
    assert np.max(np.abs(y["vn"][0] - seg.outputs["vn"])) > 1e-2


@pytest.mark.parametrize("histories", [1, 7])
def test_prefix_product_matches_sequential(histories):
    rng = np.random.default_rng(0)
    q = rng.standard_normal((4, histories, 37))
    q /= np.sqrt(np.sum(q**2, axis=0))
    out = _prefix_product(q)
    acc = q[:, :, 0]
    for k in range(1, q.shape[-1]):
        acc = _qmul(acc, q[:, :, k])
        np.testing.assert_allclose(out[:, :, k], acc, atol=1e-12)


@pytest.mark.parametrize("theta0", [0.1, 1.3, -1.45])
def test_constant_attitude_without_rates(theta0):
    """Zero rates keep the initial Euler angles, also near theta = +-90 deg."""
    t = np.linspace(0.0, 5.0, 251)
    w = np.zeros((1, len(t), 3))
    c = _attitude(t, w, np.array([0.4]), np.array([theta0]), np.array([-2.0]))
    theta = -np.arcsin(c[2, 0, 0])
    phi = np.arctan2(c[2, 1, 0], c[2, 2, 0])
    psi = np.arctan2(c[1, 0, 0], c[0, 0, 0])
    np.testing.assert_allclose(theta, theta0, atol=1e-12)
    np.testing.assert_allclose(phi, 0.4, atol=1e-10)
    np.testing.assert_allclose(psi, -2.0, atol=1e-10)


def test_apply_corrections_inverts_the_sensor_model():
    """With the true sensor errors, corrected channels equal the true CG signals."""
    errors = {
        "ax_bias": 0.1, "az_bias": -0.2, "q_bias": 0.003, "q_scale": 1.02,
        "alpha_bias": 0.01, "alpha_scale": 1.08, "beta_bias": -0.004, "beta_scale": 0.96,
        "vtas_bias": 1.2, "vtas_scale": 1.02, "theta_bias": 0.005, "h_bias": 12.0,
    }  # fmt: skip
    flight = kinematic_flight(noise=OUTPUT_NOISE_OFF, geometry=GEO, errors=errors, seed=1)
    before = {k: v.copy() for k, v in flight.measured.items()}
    out = apply_corrections(flight.t, flight.measured, errors, geometry=GEO)
    for k, v in flight.measured.items():  # inputs untouched
        np.testing.assert_array_equal(v, before[k])
    tr = flight.true
    np.testing.assert_allclose(out["alpha"], tr["alpha"], atol=2e-6)
    np.testing.assert_allclose(out["beta"], tr["beta"], atol=2e-6)
    # Pitot to CG along the vane-indicated flow direction: a few mm/s.
    np.testing.assert_allclose(out["vtas"], tr["vtas"], atol=1e-2)
    np.testing.assert_allclose(out["q"], tr["q"], atol=1e-12)
    np.testing.assert_allclose(out["theta"], tr["theta"], atol=1e-12)
    np.testing.assert_allclose(out["h"], tr["h"], atol=1e-9)
    # Accelerometer lever arm removed with a smoothed rate derivative: small residual error.
    for c in ("ax", "ay", "az"):
        assert np.max(np.abs(out[c][5:-5] - tr[c][5:-5])) < 5e-3, c


@pytest.mark.parametrize(("n", "window_s"), [(3001, 0.2), (120, 0.2), (300, 0.05)])
def test_smoothed_derivative_is_the_savitzky_golay_derivative(n, window_s):
    """The numpy local-quadratic derivative equals scipy's savgol_filter (deriv=1, mode interp:
    edges from the quadratic through the first and last windows) to rounding, and is exact for
    a quadratic."""
    from scipy.signal import savgol_filter

    t = np.arange(n) * 0.02
    rng = np.random.default_rng(n)
    y = np.column_stack([np.sin(1.3 * t), np.cos(0.4 * t), t**2]) + 1e-3 * rng.standard_normal(
        (n, 3)
    )
    got = smoothed_derivative(t, y, window_s)
    w = max(int(round(window_s / 0.02)) | 1, 5)
    ref = savgol_filter(y, w, 2, deriv=1, delta=0.02, axis=0, mode="interp")
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(smoothed_derivative(t, 3.0 * t**2 - t), 6.0 * t - 1.0, atol=1e-8)


STATE_PARAMETERS = [
    n for n, spec in PARAMETERS.items() if spec.local or n.split("_")[0] in ("ax", "ay", "az",
                                                                           "p", "q", "r")
]  # fmt: skip


@pytest.mark.parametrize("geometry", [GEO, SensorGeometry()], ids=["lever-arms", "at-cg"])
def test_tangent_model_matches_central_differences(geometry):
    """simulate_tangent's derivatives of every output with respect to every state-affecting
    parameter equal central differences of simulate (step 1e-5 of the parameter's scale,
    truncation error ~1e-9 relative) to 1e-6 of each derivative's largest value (plus the
    differences' own rounding), at a point
    with scale factors, biases, wind and a non-level attitude; the input-noise directions
    equal simulate with the perturbed inputs to first order (tactical-grade noise, 0.01 m/s^2
    and 5e-4 rad/s: the second-order remainder is 0.17 % in airspeed and scales with the noise
    level, 0.017 % at a tenth of it; asserted < 0.5 %)."""
    wind = (5.0, -3.0, 0.5)
    flight = kinematic_flight(geometry=geometry, seed=1, amplitude=2.0, wind=wind)
    seg = _segment(flight)
    par = {k: float(v[0]) for k, v in _true_params(flight, wind).items()}
    par.update(ax_bias=0.1, q_bias=0.003, p_scale=1.02, az_scale=0.98, alpha_scale=1.1,
               beta_scale=0.95, vtas_scale=1.02, theta0=par["theta0"] + 0.01)  # fmt: skip
    nominal, sens = simulate_tangent(seg, par, STATE_PARAMETERS, geometry=geometry, gravity=G)
    ref = simulate(seg, {k: np.array([v]) for k, v in par.items()}, geometry=geometry, gravity=G)
    for o in seg.outputs:
        np.testing.assert_array_equal(nominal[o], ref[o][0])
    for j, name in enumerate(STATE_PARAMETERS):
        h = 1e-5 * (abs(par[name]) + PARAMETERS[name].scale)
        batch = {k: np.array([v, v]) for k, v in par.items()}
        batch[name] = np.array([par[name] + h, par[name] - h])
        y = simulate(seg, batch, geometry=geometry, gravity=G)
        for o in seg.outputs:
            fd = wrap_angle(y[o][0] - y[o][1]) / (2 * h)
            rounding = 1e-13 * np.max(np.abs(ref[o])) / h  # of the differences themselves
            tol = 1e-6 * np.max(np.abs(fd)) + rounding
            assert np.max(np.abs(sens[o][j] - fd)) < tol, (name, o)
    rng = np.random.default_rng(3)
    n = len(seg.t)
    noise = (0.01 * rng.standard_normal((2, n, 3)), 5e-4 * rng.standard_normal((2, n, 3)))
    _, dy = simulate_tangent(seg, par, (), geometry=geometry, gravity=G, input_noise=noise)
    pert = SegmentData(
        t=seg.t,
        accel=seg.accel[None] + noise[0],
        rates=seg.rates[None] + noise[1],
        rates_dot=np.broadcast_to(seg.rates_dot, (2, n, 3)),
        outputs=seg.outputs,
    )
    y = simulate(pert, {k: np.full(2, v) for k, v in par.items()}, geometry=geometry, gravity=G)
    for o in seg.outputs:
        d = wrap_angle(y[o] - nominal[o])
        assert np.max(np.abs(dy[o] - d)) < 5e-3 * np.max(np.abs(d)), o


@pytest.mark.parametrize("geometry", [GEO, SensorGeometry()], ids=["lever-arms", "at-cg"])
def test_input_noise_adjoint_is_the_transpose_of_the_tangent_model(geometry):
    """input_noise_gradients is the exact transpose of simulate_tangent's input-noise
    directions: for random weights lambda_o and random input perturbations,
    sum_o lambda_o . dy_o equals g_accel . d_accel + g_rates . d_rates to rounding (1e-12
    relative), for every output channel alone and all together (vane, pitot and antenna lever
    arms; a non-level attitude, wind, scale factors)."""
    wind = (5.0, -3.0, 0.5)
    flight = kinematic_flight(geometry=geometry, seed=1, amplitude=2.0, wind=wind)
    seg = _segment(flight)
    par = {k: float(v[0]) for k, v in _true_params(flight, wind).items()}
    par.update(q_bias=0.003, p_scale=1.02, az_scale=0.98, alpha_scale=1.1, beta_scale=0.95,
               vtas_scale=1.02, theta0=par["theta0"] + 0.01)  # fmt: skip
    rng = np.random.default_rng(5)
    n = len(seg.t)
    noise = (rng.standard_normal((3, n, 3)), rng.standard_normal((3, n, 3)))
    _, dy = simulate_tangent(seg, par, (), geometry=geometry, gravity=G, input_noise=noise)
    lam = {o: rng.standard_normal((4, n)) for o in seg.outputs}
    for subset in [[o] for o in seg.outputs] + [list(seg.outputs)]:
        w = {o: lam[o] for o in subset}
        g_acc, g_rates = input_noise_gradients(seg, par, w, geometry=geometry, gravity=G)
        lhs = sum(np.einsum("pk,dk->dp", w[o], dy[o]) for o in subset)
        rhs = np.einsum("pik,dki->dp", g_acc, noise[0])
        rhs += np.einsum("pik,dki->dp", g_rates, noise[1])
        assert np.max(np.abs(lhs - rhs)) < 1e-12 * np.max(np.abs(lhs)), subset
    for t in (np.linspace(0.0, 1.0, 9), np.cumsum(rng.uniform(0.5, 1.5, 9))):  # uniform, not
        y, a = rng.standard_normal((2, 9)), rng.standard_normal((2, 8))
        lhs = np.sum(a * _interval_integrals(y, t))
        assert abs(lhs - np.sum(y * _interval_integrals_adjoint(a, t))) < 1e-12
