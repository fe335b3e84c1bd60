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

Large airspeed error (vtas bias 2 m/s, scale 1.04, on top of the above; limits 3 m/s and
0.05): the Dutch roll cannot identify the airspeed errors, fixes them at nominal, and the
constant wind soaks them up imperfectly: alpha_scale comes out about +0.08 off, 6 plain
(Cramér-Rao) standard errors. The consider covariance (the fixed parameters' prior, limit /
sqrt(3), docs/compatibility.md "Standard errors") covers it: every identified error within
3 standard errors, and the verdict on that alpha_scale (0.18 over its 0.15 limit by less
than 2 consider standard deviations) is warn, not fail. The short period, whose effective
airspeed bias is 2 + 0.04 V = 4.4 m/s, fails on it, as it should.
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


def fly_maneuvers(errors: dict[str, ChannelError], *, quick: bool = True, sortie: int = 0):
    """Demo sortie ``sortie`` of ``plans(quick)`` (0: the calm light-aircraft sortie, quick: 3
    maneuvers, else FTL-001) flown with the demo sensors and ``errors`` over theirs: (truth
    errors, [(maneuver type, t, channels)], the aircraft name); channels read as ingest reads
    them (GNSS interpolated)."""
    name, plan, turbulence = plans(quick=quick)[sortie]
    base = demo_sensors(name)
    sensors = dataclasses.replace(base, errors={**base.errors, **errors})
    res = fly_sortie(get_aircraft(name), plan, seed=0, turbulence=turbulence, sensors=sensors)
    tf, fast = res.measured["fast"]
    tg, gps = res.measured["gps"]
    out = []
    for m in res.maneuvers:
        sel = (tf >= m.t_start - 1e-9) & (tf <= m.t_end + 1e-9)
        t = tf[sel]
        ch = {c: fast[c][sel] for c in COMPAT_CHANNELS if c in fast}
        for c in ("vn", "ve", "vd"):  # as ingest.pipeline reads a slower group
            ch[c] = np.interp(t, tg, gps[c], left=np.nan, right=np.nan)
        out.append((m.maneuver_type, t, ch))
    return res.truth["sensors"]["errors"], out, name


def _fly(errors: dict[str, ChannelError]):
    truth, flown, name = fly_maneuvers(errors)
    return truth, {kind: (t, ch) for kind, t, ch in flown}, name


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


AIRSPEED = {"vtas": ChannelError(bias=2.0, scale=1.04, noise=0.15)}  # demo noise


@pytest.fixture(scope="module")
def large_airspeed():
    errors, maneuvers, name = _fly({**LARGE, **AIRSPEED})
    config = config_from_profile(load_profile(builtin_profiles()[name]))
    return config, errors, maneuvers


@pytest.mark.parametrize("kind", ["short_period", "dutch_roll", "roller_coaster"])
def test_a_large_airspeed_error_is_within_the_consider_standard_errors(
    large_airspeed, kind
) -> None:
    config, errors, maneuvers = large_airspeed
    # the airspeed channel alone: a qc output would identify the airspeed errors here (the
    # pitot calibration: tests/test_compat_qc.py)
    config = dataclasses.replace(config, qc_calibration=False)
    t, chans = maneuvers[kind]
    res = reconstruct(t, chans, config=config)
    assert res.converged
    truth = _effective_truth(res, errors, chans)
    free = [p for p in res.parameters if p.free and p.name in SENSOR]
    plain_z = {}
    for p in free:
        z = abs(p.value - truth[p.name]) / p.std_error
        assert z < 3.0, (p.name, p.value, truth[p.name], p.std_error)
        assert p.std_error >= p.std_error_plain
        plain_z[p.name] = abs(p.value - truth[p.name]) / p.std_error_plain
    for name in res.unidentified:  # every fixed sensor parameter (wind_d: no limit, exact)
        assert (name in res.considered) == (name in SENSOR), name
    verdicts = {c.name: c.verdict for c in res.checks}
    if kind == "dutch_roll":
        # the airspeed errors are fixed, and without the consider part alpha_scale is off
        assert {"vtas_bias", "vtas_scale"} <= set(res.unidentified)
        assert plain_z["alpha_scale"] > 3.0, plain_z
        assert res.std_error("alpha_scale") > 3.0 * res.std_error_plain("alpha_scale")
        assert verdicts["alpha_scale"] == "warn" and res.verdict == "warn"
    elif kind == "short_period":
        assert res.verdict == "fail"
        assert {n for n, v in verdicts.items() if v == "fail"} == {"vtas_bias"}
    else:  # the roller coaster identifies the airspeed errors
        assert {"vtas_bias", "vtas_scale"} <= {p.name for p in free}
        assert res.verdict == "warn"
