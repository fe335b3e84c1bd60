"""Wind and initial states as the user knows them (docs/compatibility.md, "Wind and initial
states").

Truth: a kinematically exact 40-s maneuver in calm air (``kinematic_flight``, wind 0) with
vane biases alpha 0.02 rad and beta -0.015 rad and inertial biases, default sensor noise
(vanes 0.002 rad). With the wind fixed at zero (``estimate_wind=False``, ``calm_air`` or the
sidecar flag) the fit must recover both vane biases within 3 standard errors and report the
wind as held at exactly 0; it used to hold the wind at values computed from the biased
vanes, which soaked up the biases (alpha and beta biases near 0 at noise-level residuals).
"""

from __future__ import annotations

import numpy as np
import pytest

from ingest.compatibility import CompatibilityConfig, CompatibilityError, reconstruct
from ingest.compatibility.step import coerce_settings, config_from_profile
from ingest.compatibility.synthetic import kinematic_flight

ERRORS = {"alpha_bias": 0.02, "beta_bias": -0.015, "q_bias": 0.002, "az_bias": 0.1}


@pytest.fixture(scope="module")
def calm():
    return kinematic_flight(duration=40.0, errors=ERRORS, seed=1)


def _by_name(res):
    return {p.name: p for p in res.parameters}


@pytest.mark.parametrize("settings", [{"estimate_wind": False}, {"calm_air": True}])
def test_wind_fixed_at_zero_recovers_vane_biases(calm, settings):
    res = reconstruct(calm.t, calm.measured, config=CompatibilityConfig(**settings))
    p = _by_name(res)
    for name in ("alpha_bias", "beta_bias"):
        assert p[name].free
        assert abs(p[name].value - ERRORS[name]) < 3 * p[name].std_error, name
        # a fit that put the bias into the wind would leave it near zero
        assert abs(p[name].value) > 0.5 * abs(ERRORS[name])
    for w in ("wind_n", "wind_e", "wind_d"):
        assert not p[w].free and p[w].value == 0.0


def test_wind_fixed_at_given_values(calm):
    cfg = CompatibilityConfig(estimate_wind=False, values={"wind_n": 3.0})
    p = _by_name(reconstruct(calm.t, calm.measured, config=cfg))
    assert (p["wind_n"].value, p["wind_e"].value, p["wind_d"].value) == (3.0, 0.0, 0.0)


def test_sidecar_calm_air_flag_fixes_wind():
    notes: list[str] = []
    cfg = config_from_profile(None, notes=notes, calm_air=True)
    assert cfg.calm_air and any("calm_air" in n for n in notes)
    # an explicit wind request wins over the sidecar flag
    cfg = config_from_profile(None, settings={"estimate_wind": True}, calm_air=True)
    assert not cfg.calm_air and cfg.estimate_wind


def test_calm_air_with_estimated_wind_is_refused():
    with pytest.raises(ValueError, match="calm_air"):
        CompatibilityConfig(calm_air=True, estimate_wind=True)
    with pytest.raises(CompatibilityError, match="calm_air"):
        config_from_profile(None, settings={"calm_air": True, "estimate_wind": True})


def test_initial_states_first_sample(calm):
    cfg = CompatibilityConfig(initial_states="first_sample", calm_air=True)
    res = reconstruct(calm.t, calm.measured, config=cfg)
    p = _by_name(res)
    for name in ("u0", "v0", "w0", "phi0", "theta0", "psi0"):
        assert not p[name].free
    assert abs(p["phi0"].value - calm.true["phi"][0]) < 0.01
    assert np.isclose(p["u0"].value, calm.true["vtas"][0] * np.cos(calm.true["alpha"][0]), atol=2)
    assert coerce_settings({"initial_states": "first_sample"}) == {"initial_states": "first_sample"}
    with pytest.raises(CompatibilityError, match="initial_states"):
        coerce_settings({"initial_states": "guess"})
