"""Standard errors of the compatibility fit: input-noise share and residual-colour correction.

Output error treats the measured accelerations and rates as exact, so noise on them (a random
walk in the integrated states) makes the plain Cramér-Rao bounds optimistic (Klein & Morelli
2006, chs. 6 and 10; Jategaonkar 2015, ch. 4). The fit adds the input-noise share by
the adjoint of the tangent model; these tests check it against the injected truth.
"""

from __future__ import annotations

import numpy as np

from ingest.compatibility import CompatibilityConfig, SensorGeometry, reconstruct
from ingest.compatibility.estimator import input_noise_sigma, lagged_information
from ingest.compatibility.synthetic import kinematic_flight

GEO = SensorGeometry(alpha_vane=(4.0, 0.5, -0.3), accelerometer=(0.5, 0.2, 0.1))
ERRORS = {"ax_bias": 0.1, "az_bias": 0.2, "p_bias": 0.002, "q_bias": -0.003, "r_bias": 0.001,
          "alpha_bias": 0.01, "alpha_scale": 1.1}  # fmt: skip
# Tactical-grade IMU at 50 Hz: 0.03 deg/s and 0.01 m/s^2 white noise per sample.
INPUT_NOISE = {"p": 5e-4, "q": 5e-4, "r": 5e-4, "ax": 0.01, "ay": 0.01, "az": 0.01}


def test_noise_level_from_second_differences():
    t = np.arange(3001) / 50.0
    rng = np.random.default_rng(4)
    x = 0.1 * np.sin(0.5 * t) + 0.002 * rng.standard_normal(len(t))
    assert abs(input_noise_sigma(x[:, None])[0] / 0.002 - 1.0) < 0.05


def test_input_noise_enters_the_standard_errors():
    flight = kinematic_flight(geometry=GEO, errors=ERRORS, noise=INPUT_NOISE, seed=31)
    ch = {k: v for k, v in flight.measured.items() if k not in ("vn", "ve", "vd")}
    honest = reconstruct(flight.t, ch, config=CompatibilityConfig(geometry=GEO))
    plain = reconstruct(flight.t, ch, config=CompatibilityConfig(geometry=GEO, input_noise_draws=0))
    for name, true in ERRORS.items():
        est = honest.parameter(name)
        assert abs(est.value - true) < 3.0 * est.std_error, (name, est.value, true)
    # The gyro biases are the ones the input noise hurts: plain bounds at least 2x too small.
    for name in ("p_bias", "q_bias", "r_bias"):
        assert honest.std_error(name) > 2.0 * plain.std_error(name), name


def test_no_input_noise_leaves_the_bounds_unchanged():
    flight = kinematic_flight(geometry=GEO, errors=ERRORS, seed=32)
    ch = {k: v for k, v in flight.measured.items() if k not in ("vn", "ve", "vd")}
    a = reconstruct(flight.t, ch, config=CompatibilityConfig(geometry=GEO))
    b = reconstruct(flight.t, ch, config=CompatibilityConfig(geometry=GEO, input_noise_draws=0))
    for name in ERRORS:
        assert abs(a.std_error(name) / b.std_error(name) - 1.0) < 0.01, name


def test_lagged_information_matches_direct_sum():
    """The FFT form of sum_k w(k) sum_i W(i)' Rvv(k) W(i-k) equals the direct double sum."""
    rng = np.random.default_rng(0)
    ny, n, npar, lmax = 3, 40, 4, 6
    v = rng.standard_normal((ny, n))
    w = rng.standard_normal((ny, n, npar))
    direct = np.zeros((npar, npar))
    for k in range(-lmax, lmax + 1):
        r = np.zeros((ny, ny))
        for m in range(max(0, k), min(n, n + k)):
            r += np.outer(v[:, m], v[:, m - k]) / n
        for i in range(max(0, k), min(n, n + k)):
            direct += (1.0 - abs(k) / (lmax + 1.0)) * w[:, i, :].T @ r @ w[:, i - k, :]
    direct = 0.5 * (direct + direct.T)
    np.testing.assert_allclose(lagged_information(v, w, lmax), direct, rtol=1e-10, atol=1e-10)


def test_colored_residual_option_runs_and_is_close_for_white_residuals():
    flight = kinematic_flight(geometry=GEO, errors=ERRORS, seed=33)
    ch = {k: v for k, v in flight.measured.items() if k not in ("vn", "ve", "vd")}
    base = CompatibilityConfig(geometry=GEO, input_noise_draws=0)
    white = reconstruct(flight.t, ch, config=base)
    colored = reconstruct(
        flight.t, ch,
        config=CompatibilityConfig(geometry=GEO, input_noise_draws=0, colored_residuals=True),
    )  # fmt: skip
    for name in ERRORS:
        ratio = colored.std_error(name) / white.std_error(name)
        assert 0.6 < ratio < 1.6, (name, ratio)


def test_input_noise_bias_of_the_air_data_scale_factors(monkeypatch):
    """Gyro and accelerometer noise biases the air-data scale factors low (errors in variables:
    the modelled flow angle a scale multiplies carries the integrated input noise).
    Antithetic pairs of added input noise (+n, -n) cancel the first-order response, so their
    mean less the noise-free-input fit is the second-order bias; with ``input_noise_bias`` the
    fit removes most of it (``estimator._input_noise_bias``)."""
    import sys

    import ingest.compatibility.estimator as estimator

    rc = sys.modules["ingest.compatibility.reconstruct"]  # the package exports the function
    geo = SensorGeometry(alpha_vane=(4.0, 0.5, -0.3), beta_vane=(4.0, 0.0, -0.5),
                         accelerometer=(0.5, 0.2, 0.1))  # fmt: skip
    errors = {"alpha_scale": 1.1, "beta_scale": 0.95, "vtas_scale": 1.03, "alpha_bias": 0.01}
    inputs = ("p", "q", "r", "ax", "ay", "az")
    flight = kinematic_flight(duration=30.0, geometry=geo, errors=errors, seed=2,
                              noise=dict.fromkeys(inputs, 0.0))  # fmt: skip
    ch0 = {k: v for k, v in flight.measured.items() if k not in ("vn", "ve", "vd")}
    removed = []
    bias = estimator._input_noise_bias

    def keep(*args):
        b = bias(*args)
        removed.append(dict(zip(args[0].labels(), b, strict=True)))
        return b

    monkeypatch.setattr(estimator, "_input_noise_bias", keep)
    fit_output_error = estimator.fit_output_error

    def corrected_fit(*args, **kwargs):
        return fit_output_error(*args, **{**kwargs, "input_noise_bias": True})

    monkeypatch.setattr(rc, "fit_output_error", corrected_fit)
    config = CompatibilityConfig(geometry=geo)
    base = reconstruct(flight.t, ch0, config=config)
    names = ("alpha_scale", "beta_scale")
    rng = np.random.default_rng(1)
    corrected = {n: [] for n in names}
    plain = {n: [] for n in names}
    for _ in range(12):  # five times tactical grade: 2.5e-3 rad/s, 0.02 m/s^2
        noise = {c: rng.standard_normal(len(flight.t)) * (2.5e-3 if c in "pqr" else 0.02)
                 for c in inputs}  # fmt: skip
        for sign in (1.0, -1.0):
            ch = dict(ch0)
            for c, v in noise.items():
                ch[c] = ch0[c] + sign * v
            fit = reconstruct(flight.t, ch, config=config)
            for n in names:
                se = base.parameter(n).std_error
                d = (fit.parameter(n).value - base.parameter(n).value) / se
                corrected[n].append(d)
                plain[n].append(d + removed[-1][n] / se)
    for n in names:
        assert np.mean(plain[n]) < -0.2, (n, np.mean(plain[n]))  # the bias is there ...
        assert abs(np.mean(corrected[n])) < 0.15, (n, np.mean(corrected[n]))  # ... and removed
