"""Output-error flight-path reconstruction recovers injected sensor errors.

Known truth: kinematically exact synthetic maneuvers (``ingest.compatibility.synthetic``,
independent DOP853 integration) with injected biases and scale factors and seeded white noise
on the outputs. Criteria (Klein & Morelli 2006, chs. 6 and 10; Jategaonkar 2015, ch. 10):
every injected error within 3 Cramér-Rao standard errors; the larger ones (at least half their
default limit) within 10 %; the verdict fails the maneuver with the largest injected error.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ingest.compatibility import (
    CompatibilityConfig,
    SensorGeometry,
    apply_corrections,
    reconstruct,
    reconstruct_record,
)
from ingest.compatibility.config import default_max_bias, default_max_scale_error
from ingest.compatibility.synthetic import kinematic_flight

GEO = SensorGeometry(
    alpha_vane=(4.0, 0.5, -0.3),
    beta_vane=(4.0, 0.0, -0.5),
    accelerometer=(0.5, 0.2, 0.1),
    pitot=(4.5, 0.0, -0.2),
    gps_antenna=(1.0, 0.3, -1.2),
)
ERRORS = {
    "ax_bias": 0.1, "ay_bias": -0.05, "az_bias": 0.2,
    "p_bias": 0.002, "q_bias": -0.003, "r_bias": 0.001,
    "alpha_bias": 0.01, "alpha_scale": 1.1, "beta_bias": -0.005, "beta_scale": 0.95,
    "vtas_bias": 2.0, "vtas_scale": 1.03,
}  # fmt: skip
NO_INERTIAL_VELOCITY = ("vn", "ve", "vd")


def _nominal(name: str) -> float:
    return 1.0 if name.endswith("_scale") else 0.0


def _is_large(name: str, value: float) -> bool:
    ch = name.rsplit("_", 1)[0]
    limit = (default_max_scale_error() if name.endswith("_scale") else default_max_bias())[ch]
    return abs(value - _nominal(name)) >= 0.5 * limit


def _check_recovery(result, errors):
    for name, true in errors.items():
        est = result.parameter(name)
        assert est.free, name
        assert abs(est.value - true) < 3.0 * est.std_error, (name, est.value, true, est.std_error)
        if _is_large(name, true):
            rel = abs(est.value - true) / abs(true - _nominal(name))
            assert rel < 0.10, (name, est.value, true)


def _channels(flight, drop=()):
    return {k: v for k, v in flight.measured.items() if k not in drop}


@pytest.mark.parametrize("seed", [11, 12])
def test_recovers_biases_and_scale_factors_without_inertial_velocity(seed):
    flight = kinematic_flight(geometry=GEO, errors=ERRORS, speed_change=15.0, seed=seed)
    result = reconstruct(
        flight.t, _channels(flight, NO_INERTIAL_VELOCITY), config=CompatibilityConfig(geometry=GEO)
    )
    assert result.converged
    _check_recovery(result, ERRORS)
    assert not any(n.startswith("wind") for n in result.covariance_names)
    # Residuals are the injected white noise (DEFAULT_NOISE): RMS within 10 % of it.
    fits = {f.name: f for f in result.fits}
    assert fits["alpha"].source == "alpha_vane"
    assert abs(fits["alpha"].rms / 0.002 - 1.0) < 0.1
    assert abs(fits["vtas"].rms / 0.3 - 1.0) < 0.1
    assert abs(fits["h"].rms / 1.0 - 1.0) < 0.1


def test_recovers_wind_and_errors_with_inertial_velocity():
    wind = (8.0, -5.0, 0.4)
    flight = kinematic_flight(geometry=GEO, errors=ERRORS, wind=wind, speed_change=15.0, seed=5)
    result = reconstruct(flight.t, _channels(flight), config=CompatibilityConfig(geometry=GEO))
    assert result.converged
    _check_recovery(result, ERRORS)
    for axis, true in zip("ned", wind, strict=True):
        est = result.parameter(f"wind_{axis}")
        assert abs(est.value - true) < 3.0 * est.std_error, (axis, est.value, true)
        assert abs(est.value - true) < 0.3  # m/s


def test_noise_free_channels_converge():
    """Altitude and airspeed without noise (as when derived at ingest from simulated pressures,
    the ingest benchmark's file): R is held at the noise floor instead of shrinking without
    bound, so the fit converges (it used to stop at max_iterations, unconverged) and still
    recovers the errors."""
    errors = {"az_bias": 0.1, "q_bias": 0.002}
    flight = kinematic_flight(rate=100.0, errors=errors, seed=7, noise={"h": 0.0})
    result = reconstruct(flight.t, _channels(flight), config=CompatibilityConfig())
    assert result.converged and result.iterations <= 10  # without the floor: 13, unconverged
    _check_recovery(result, errors)


def test_input_scale_factors_and_attitude_biases_when_asked():
    errors = {**ERRORS, "q_scale": 1.03, "theta_bias": 0.01, "phi_bias": -0.008}
    flight = kinematic_flight(geometry=GEO, errors=errors, speed_change=15.0, seed=8, amplitude=1.5)
    config = CompatibilityConfig(
        geometry=GEO,
        free=tuple(ERRORS) + ("q_scale", "theta_bias", "phi_bias", "u0", "v0", "w0", "phi0",
                              "theta0", "psi0", "h0", "wind_n", "wind_e", "wind_d"),
    )  # fmt: skip
    result = reconstruct(flight.t, _channels(flight), config=config)
    _check_recovery(result, errors)


def test_verdict_flags_the_maneuver_with_the_largest_error():
    """Three maneuvers, alpha-vane bias 0.1, 0.3 and 3 deg (limit 2 deg): only the last fails,
    and it fails on alpha_bias."""
    deg = np.pi / 180.0
    verdicts = []
    for k, bias in enumerate((0.1 * deg, 0.3 * deg, 3.0 * deg)):
        errors = {"az_bias": 0.05, "q_bias": 0.001, "alpha_bias": bias, "alpha_scale": 1.04}
        flight = kinematic_flight(duration=40.0, geometry=GEO, errors=errors, seed=20 + k)
        result = reconstruct(
            flight.t, _channels(flight, NO_INERTIAL_VELOCITY),
            config=CompatibilityConfig(geometry=GEO),
        )  # fmt: skip
        verdicts.append(result.verdict)
        failed = [c.name for c in result.checks if c.verdict == "fail"]
        if k == 2:
            assert failed == ["alpha_bias"]
    assert verdicts[:2] == ["pass", "pass"]
    assert verdicts[2] == "fail"
    json.dumps(result.summary())  # storable as a check result


def test_corrected_channels_match_truth():
    flight = kinematic_flight(geometry=GEO, errors=ERRORS, speed_change=15.0, seed=4)
    ch = _channels(flight, NO_INERTIAL_VELOCITY)
    result = reconstruct(flight.t, ch, config=CompatibilityConfig(geometry=GEO))
    tr = flight.true
    # Corrected measurements: remaining error is noise (0.002 rad) plus estimation error.
    d = result.corrected["alpha"] - tr["alpha"]
    assert abs(np.mean(d)) < 5e-4 and np.std(d) < 0.0025
    # Reconstructed (model) flow angles and airspeed follow the truth closely.
    assert np.sqrt(np.mean((result.reconstructed["alpha"] - tr["alpha"]) ** 2)) < 5e-4
    assert np.sqrt(np.mean((result.reconstructed["vtas"] - tr["vtas"]) ** 2)) < 0.2
    # apply_corrections on the record channels gives the same as the result's corrected set.
    again = apply_corrections(flight.t, ch, result)
    np.testing.assert_allclose(again["alpha"], result.corrected["alpha"])
    # Stored time histories: measured under its source name beside the model output.
    sig = result.signals()
    np.testing.assert_array_equal(sig["alpha_vane"], ch["alpha_vane"])
    np.testing.assert_array_equal(sig["alpha_vane_reconstructed"], result.predicted["alpha"])


def test_slow_channels_with_gaps_and_whole_record_windows():
    """h at 10 Hz (NaN between samples) and a 120-s record fitted in 40-s windows: sensor
    errors common, initial states per window."""
    errors = {"ax_bias": 0.08, "az_bias": -0.15, "p_bias": 0.002, "alpha_bias": 0.015,
              "alpha_scale": 1.08, "vtas_bias": 1.5}  # fmt: skip
    flight = kinematic_flight(
        duration=120.0, geometry=GEO, errors=errors, speed_change=15.0, seed=9
    )
    ch = _channels(flight, NO_INERTIAL_VELOCITY)
    h = ch["h"].copy()
    h[np.arange(len(h)) % 5 != 0] = np.nan
    ch["h"] = h
    result = reconstruct_record(
        flight.t, ch, config=CompatibilityConfig(geometry=GEO), window_s=40.0
    )
    assert len(result.windows) == 3
    assert result.converged
    _check_recovery(result, errors)
    assert {p.window for p in result.parameters if p.name == "u0"} == {0, 1, 2}
    assert len(result.predicted["alpha"]) == len(flight.t)


def test_consider_covariance_predicts_what_a_wrong_fixed_value_moves():
    """The consider part (M^-1 M_fc) P_c (M^-1 M_fc)' is the free estimates' response to the
    fixed parameter times its prior: moving the fixed value by delta moves each free estimate
    by delta / sigma * sqrt(diag) (refit, not linearised), with the sign pattern of the
    off-diagonal terms. vtas_scale is fixed with vtas_bias free, so the bias row stands for
    the effective bias b + (K - 1) mean(V): the raw bias moves by -delta mean(V) on top."""
    flight = kinematic_flight(geometry=GEO, errors=ERRORS, wind=(8.0, -5.0, 0.4), seed=21)
    sigma, delta = 0.01, 0.01
    fits = []
    for k in (1.03, 1.03 + delta):
        config = CompatibilityConfig(geometry=GEO, fixed=("vtas_scale",), values={"vtas_scale": k})
        fits.append(
            reconstruct(flight.t, _channels(flight), config=config,
                        prior_std_errors={"vtas_scale": sigma})
        )  # fmt: skip
    a, b = fits
    assert a.considered == {"vtas_scale": sigma}
    names = list(a.covariance_names)
    share = (a.covariance - a.covariance_plain) * (delta / sigma) ** 2  # predicted shift products
    shift = np.array([b.value(n) - a.value(n) for n in names])
    i_b = names.index("vtas_bias")
    mean_v = float(np.mean(a.reconstructed["vtas"]))
    shift[i_b] += delta * mean_v  # effective bias
    predicted = np.sqrt(np.clip(np.diag(share), 0.0, None))
    big = [i for i in range(len(names)) if predicted[i] > 0.1 * a.std_error_plain(names[i])]
    assert {"ax_bias", "beta_bias", "vtas_bias", "wind_e"} <= {names[i] for i in big}
    for i in big:
        assert abs(abs(shift[i]) / predicted[i] - 1.0) < 0.1, (names[i], shift[i], predicted[i])
    top = sorted(big, key=lambda i: -predicted[i] / a.std_error_plain(names[i]))[:4]
    for i in top:
        for j in top:
            assert np.sign(shift[i] * shift[j]) == np.sign(share[i, j]), (names[i], names[j])
    # the plain bound is M^-1 with the input-noise share, unchanged by the consider part
    plain = reconstruct(flight.t, _channels(flight), config=CompatibilityConfig(
        geometry=GEO, fixed=("vtas_scale",), values={"vtas_scale": 1.03}))  # fmt: skip
    np.testing.assert_allclose(a.covariance_plain, plain.covariance, rtol=1e-9, atol=0.0)
    assert plain.considered == {}
    assert plain.std_error("az_bias") == plain.std_error_plain("az_bias")
