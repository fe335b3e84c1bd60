"""Compatibility check of a windup turn in turbulence (filter error) against the 6-DOF simulation.

The demo jet (ftdb.sim, clean-light, 160 m/s at 5000 m, wind (8, 2, 0) m/s, Dryden sigma
1 m/s: the demo's FTJ-002 leg) flies the project's windup turn (bank ramped to nz 2.5, 35 s),
measured by the demo sensors (alpha vane K = 1.06, biases and noise on every channel,
10-Hz GNSS velocities). Known truth: the injected sensor errors. In a windup turn the vane
scale factor is seen only through a slow alpha ramp that the gust could also make, so the
filter-error estimate rests on the gust model (first-order, isotropic, NED) and is biased
against the simulation's body-axis Dryden gusts driving the motion (about -0.3 on every
seed, 5 plain standard errors). Criteria: the verdict does not fail on it, and the bound the
check uses (plain bound and gust-model sensitivity) covers the injected error within 3.
"""

from __future__ import annotations

import numpy as np
import pytest

from ingest.compatibility import CompatibilityConfig, SensorGeometry
from ingest.compatibility.filter_error import run_filter_error

sim = pytest.importorskip("ftdb.sim")
sortie = pytest.importorskip("ftdb.sim.sortie")

ALPHA_SCALE = 1.06  # demo_errors()["alpha_vane"].scale


@pytest.fixture(scope="module")
def windup():
    """(t, channels, geometry) of the windup turn window, fast channels at 50 Hz and the
    10-Hz GNSS velocities (NaN between their samples)."""
    sensors = sim.demo_sensors("ftdb-jet")
    plan = sortie.SortiePlan(
        name="windup",
        legs=(sortie.Leg(5000.0, 160.0, "clean-light", ("windup_turn",)),),
        wind=(8.0, 2.0, 0.0),
        trim_time=2.0,
    )
    res = sortie.fly_sortie("ftdb-jet", plan, seed=0, turbulence=1.0, sensors=sensors)
    m = res.maneuvers[0]
    tf, fast = res.measured["fast"]
    tg, gps = res.measured["gps"]
    sel = (tf >= m.t_start) & (tf <= m.t_end)
    names = ("ax", "ay", "az", "p", "q", "r", "alpha_vane", "beta_vane", "vtas", "phi",
             "theta", "psi", "h")  # fmt: skip
    channels = {k: fast[k][sel] for k in names}
    idx = np.searchsorted(tf, tg)
    for k in ("vn", "ve", "vd"):
        a = np.full(len(tf), np.nan)
        a[idx] = gps[k]
        channels[k] = a[sel]
    geometry = SensorGeometry(
        alpha_vane=sensors.alpha_vane_position,
        beta_vane=sensors.beta_vane_position,
        accelerometer=sensors.accel_position,
    )
    return tf[sel], channels, geometry


def test_windup_turn_in_turbulence_does_not_fail_on_the_gust_model(windup):
    t, channels, geometry = windup
    result, figures = run_filter_error(t, channels, config=CompatibilityConfig(geometry=geometry))
    assert result.verdict != "fail", [c.message for c in result.checks if c.verdict == "fail"]
    check = next(c for c in result.checks if c.name == "alpha_scale")
    est = result.parameter("alpha_scale")
    assert est.free
    # the check's bound (plain and gust model) covers the injected scale factor
    assert abs(est.value - ALPHA_SCALE) < 3.0 * check.std_error, check.message
    # ... and it is the gust-model part that does (the plain bound is optimistic here)
    gust = figures["gust_model_std_errors"]["alpha_scale"]
    assert gust > 2.0 * est.std_error
    assert check.std_error == pytest.approx(np.hypot(est.std_error, gust))
    assert "gust model" in check.message
