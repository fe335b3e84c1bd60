"""Air-data scale factors without excitation are held before the fit (single maneuvers).

Truth: kinematically exact synthetic maneuvers (``ingest.compatibility.synthetic``) with
seeded white noise. A flow angle that varies barely more than its noise (as beta on a phugoid
or a roller coaster) gives the fit nothing but model error to go on; its scale factor is held
at its prior with a reason. Noise-free data are never held.
"""

from __future__ import annotations

import numpy as np
import pytest

from ftdb.noise import noise_std
from ingest.compatibility import CompatibilityConfig, reconstruct
from ingest.compatibility.excitation import unexcited_scale_factors
from ingest.compatibility.synthetic import DEFAULT_NOISE, kinematic_flight

NO_VEL = ("vn", "ve", "vd")


def _channels(flight):
    return {k: v for k, v in flight.measured.items() if k not in NO_VEL}


def test_noise_std_from_second_differences() -> None:
    """White noise of 0.002 on a smooth 0.1 Hz sine at 50 Hz: within 5 % (6000 samples)."""
    rng = np.random.default_rng(3)
    t = np.arange(6000) / 50.0
    x = 0.05 * np.sin(2 * np.pi * 0.1 * t) + rng.normal(0.0, 0.002, t.size)
    assert noise_std(x) == pytest.approx(0.002, rel=0.05)
    assert noise_std(0.05 * np.sin(2 * np.pi * 0.1 * t)) < 1e-5  # no noise: (almost) none
    held = unexcited_scale_factors({"beta": rng.normal(0.0, 0.002, 3000), "alpha": x},
                                   ("alpha_scale", "beta_scale"), 2.0)  # fmt: skip
    assert list(held) == ["beta_scale"] and "excitation_ratio" in held["beta_scale"]
    assert unexcited_scale_factors({"beta": rng.normal(0.0, 0.002, 3000)}, ("beta_scale",),
                                   0.0) == {}  # fmt: skip


def test_flow_angles_at_noise_level_hold_their_scale_factors() -> None:
    """Flow-angle excitation 2 % of the usual (alpha and beta vary about 1x their noise): both
    scale factors held at 1 with the reason, the fit converges, the biases are still within 3
    standard errors; the airspeed (a 15 m/s change) keeps its scale factor."""
    errors = {"alpha_bias": 0.01, "beta_bias": -0.005, "vtas_scale": 1.03}
    fl = kinematic_flight(errors=errors, amplitude=0.02, speed_change=15.0, seed=4)
    res = reconstruct(fl.t, _channels(fl), config=CompatibilityConfig())
    assert res.converged
    for name in ("alpha_scale", "beta_scale"):
        p = res.parameter(name)
        assert not p.free and p.value == 1.0 and "its noise" in (p.reason or ""), p
    assert res.parameter("vtas_scale").free
    for name in ("alpha_bias", "beta_bias"):
        p = res.parameter(name)
        assert abs(p.value - errors[name]) < 3 * p.std_error, (name, p.value, p.std_error)
    # the test off: the scale factors are estimated again
    off = reconstruct(fl.t, _channels(fl), config=CompatibilityConfig(excitation_ratio=0.0))
    assert "excitation_ratio" not in " ".join(p.reason or "" for p in off.parameters)


def test_noise_free_data_keep_every_scale_factor_free() -> None:
    """Exact data (no noise at all): nothing is held for want of excitation, and the injected
    scale factors come back to 1e-6."""
    errors = {"alpha_scale": 1.05, "beta_scale": 0.96, "vtas_scale": 1.02}
    zero = dict.fromkeys(DEFAULT_NOISE, 0.0)
    fl = kinematic_flight(errors=errors, noise=zero, amplitude=0.3, speed_change=10.0, seed=1)
    res = reconstruct(fl.t, _channels(fl), config=CompatibilityConfig())
    for name, true in errors.items():
        p = res.parameter(name)
        assert p.free and abs(p.value - true) < 1e-6, (name, p.value)
