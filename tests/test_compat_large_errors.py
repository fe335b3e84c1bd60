"""Large sensor errors on the demo's light-aircraft maneuvers (issue 3, item 6, "within 10 %").

Truth: the quick demo's light sortie (``ftdb.sim.demo.plans(quick=True)``: short period, Dutch
roll, roller coaster; calm air, constant wind) flown by ``fly_sortie`` with the demo sensors
(noise, positions, rate groups) and these errors raised to half their limits or more:
alpha vane scale 1.10, sideslip vane bias -1.2 deg and scale 0.90, az bias 0.25 m/s^2, p bias
-0.006 rad/s, q bias 0.008 rad/s (limits 0.035 rad, |K-1| 0.15, 0.3 m/s^2, 0.01 rad/s).
Channels are read as the ingest pipeline reads them (10-Hz GNSS velocities interpolated onto
the 50-Hz base). The effective truth is that of tests/test_compat_maneuvers.py.

Criteria: every identified sensor error within 3 standard errors of the effective truth; the
large ones (at least half their limit) within 10 % of their deviation from nominal wherever
the maneuver resolves 10 % (0.1 |error| >= 2 standard errors; a 10-s short period or Dutch
roll gives the alpha scale factor a standard error of about 0.01, so 10 % of 0.10 is one
standard error there and the criterion is statistical, not a test of the estimator); a
3-deg alpha-vane bias added to one maneuver only makes that maneuver, and only that one,
fail, on alpha_bias; the others warn on their large errors.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ftdb.sim import fly_sortie, get_aircraft
from ftdb.sim.demo import plans
from ftdb.sim.sensors import ChannelError, demo_sensors
from ingest.compatibility import reconstruct
from ingest.compatibility.step import COMPAT_CHANNELS, config_from_profile
from ingest.profiles import builtin_profiles, load_profile
from tests.test_compat_maneuvers import SENSOR, _effective_truth, _is_large

DEG = math.pi / 180.0
LARGE = {
    "alpha_vane": ChannelError(bias=0.5 * DEG, scale=1.10, noise=0.05 * DEG),
    "beta_vane": ChannelError(bias=-1.2 * DEG, scale=0.90, noise=0.05 * DEG),
    "az": ChannelError(bias=0.25, noise=0.03),
    "p": ChannelError(bias=-0.006, noise=0.05 * DEG),
    "q": ChannelError(bias=0.008, noise=0.05 * DEG),
}


def _fly(errors: dict[str, ChannelError]):
    name, plan, turbulence = plans(quick=True)[0]
    base = demo_sensors(name)
    sensors = dataclasses.replace(base, errors={**base.errors, **errors})
    res = fly_sortie(get_aircraft(name), plan, seed=0, turbulence=turbulence, sensors=sensors)
    tf, fast = res.measured["fast"]
    tg, gps = res.measured["gps"]
    out = {}
    for m in res.maneuvers:
        sel = (tf >= m.t_start - 1e-9) & (tf <= m.t_end + 1e-9)
        t = tf[sel]
        ch = {c: fast[c][sel] for c in COMPAT_CHANNELS if c in fast}
        for c in ("vn", "ve", "vd"):  # as ingest.pipeline reads a slower group
            ch[c] = np.interp(t, tg, gps[c], left=np.nan, right=np.nan)
        out[m.maneuver_type] = (t, ch)
    return res.truth["sensors"]["errors"], out, name


@pytest.fixture(scope="module")
def large():
    errors, maneuvers, name = _fly(LARGE)
    config = config_from_profile(load_profile(builtin_profiles()[name]))
    return config, errors, maneuvers


@pytest.mark.parametrize("kind", ["short_period", "dutch_roll", "roller_coaster"])
def test_large_errors_are_recovered(large, kind) -> None:
    config, errors, maneuvers = large
    t, chans = maneuvers[kind]
    res = reconstruct(t, chans, config=config)
    assert res.converged
    truth = _effective_truth(res, errors, chans)
    free = [p for p in res.parameters if p.free and p.name in SENSOR]
    checked = 0
    for p in free:
        z = abs(p.value - truth[p.name]) / p.std_error
        assert z < 3.0, (p.name, p.value, truth[p.name], p.std_error)
        if _is_large(p.name, truth[p.name]):
            nominal = 1.0 if p.name.endswith("_scale") else 0.0
            tol = 0.1 * abs(truth[p.name] - nominal)
            if tol >= 2.0 * p.std_error:
                assert abs(p.value - truth[p.name]) < tol, (p.name, p.value, truth[p.name])
                checked += 1
    assert checked >= 3  # at least the az, p and q biases
    assert res.verdict == "warn"
    warned = {c.name for c in res.checks if c.verdict == "warn"}
    assert {"az_bias", "q_bias"} <= warned


def test_the_maneuver_with_the_largest_error_is_the_one_that_fails(large) -> None:
    config, _, maneuvers = large
    good = {kind: reconstruct(t, ch, config=config).verdict for kind, (t, ch) in maneuvers.items()}
    assert all(v == "warn" for v in good.values()), good  # large errors, none over a limit
    for carrier, (t, chans) in maneuvers.items():  # the 3-deg bias in this maneuver only
        bad = {**chans, "alpha_vane": chans["alpha_vane"] + 3.0 * DEG}
        res = reconstruct(t, bad, config=config)
        assert res.verdict == "fail", carrier
        assert {c.name for c in res.checks if c.verdict == "fail"} == {"alpha_bias"}, carrier
