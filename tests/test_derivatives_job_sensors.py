"""Derivatives job with the accelerometers away from the CG (issue 5): the demo light
aircraft's accelerometer sits 0.15 m below and 0.25 m ahead of the CG, so in an aileron roll
the measured ay carries -0.15 m * p' (p' up to about 4 rad/s^2) besides the side force.
Used as the CG's ay, it gave CYb about -25 % off in every demo configuration. Truth: ftdb.sim
6-DOF (ftdb-light clean, 1500 m, 60 m/s), the demo sensor positions and white noise."""

from __future__ import annotations

import numpy as np
import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.estimation import Maneuver  # noqa: E402
from analysis.jobs.derivatives import accelerations_at_cg, run_derivatives  # noqa: E402
from ftdb.runs import run_summary  # noqa: E402
from ftdb.sim.demo import sensor_positions  # noqa: E402
from ftdb.sim.sensors import ChannelError, SensorModel, demo_errors  # noqa: E402
from tests.catalog_fill import add_maneuver_record, sim_aircraft_definition  # noqa: E402

UNITS = {"beta": "rad", "p": "rad/s", "r": "rad/s", "q": "rad/s", "phi": "rad",
         "theta": "rad", "alpha": "rad", "ay": "m/s^2", "da": "rad", "dr": "rad",
         "qbar": "Pa", "vtas": "m/s"}  # fmt: skip
ACCEL = sensor_positions("ftdb-light")["accelerometer"]
LATERAL = ("CYb", "Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr")


def _definition(positions: bool) -> dict:
    d = sim_aircraft_definition("ftdb-light", "I")
    if positions:
        d["sensor_positions"] = {"accelerometer": list(ACCEL)}
    return d


def _fly(catalog, name: str, inputs: dict, mtype: str, seed: int) -> None:
    """A maneuver measured by noisy sensors, the accelerometer at the demo position (vanes at
    the CG, no biases or scale factors: those are the compatibility check's business)."""
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    errors = {k: ChannelError(noise=e.noise) for k, e in demo_errors().items()}
    sensors = SensorModel(errors=errors, accel_position=ACCEL)
    res = sim.simulate(ac, tp, duration=14.0, inputs=inputs, dt=0.005, rate=50.0, seed=seed,
                       sensors=sensors)  # fmt: skip
    _, m = res.measured["fast"]
    ch = {k: np.asarray(m[k], float) for k in UNITS if k in m}
    ch["beta"], ch["alpha"] = np.asarray(m["beta_vane"]), np.asarray(m["alpha_vane"])
    ch["qbar"] = np.asarray(res.true["qbar"], float)
    add_maneuver_record(catalog, "ftdb-light", name, res.t, ch, UNITS, mtype)


@pytest.fixture
def light_pair(catalog):
    da = {"da": lambda t: sim.inputs.doublet(t, t0=1.0, dt=0.8, amplitude=0.05)}
    dr = {"dr": lambda t: sim.inputs.doublet(t, t0=1.0, dt=0.8, amplitude=0.05)}
    return catalog, da, dr


@pytest.mark.parametrize("positions", [True, False])
def test_lateral_with_accelerometer_off_the_cg(light_pair, positions):
    """With the definition's position, CYb and the other primary derivatives are within 5 %
    of truth; without it (accelerometer taken at the CG), CYb is off by more than 15 %."""
    catalog, da, dr = light_pair
    catalog.add_aircraft(_definition(positions))
    _fly(catalog, "A1", da, "aileron_roll", 1)
    _fly(catalog, "R1", dr, "dutch_roll", 2)
    aero = sim.get_aircraft("ftdb-light").aero_for("clean")
    res = run_derivatives(catalog, "type=dutch_roll,aileron_roll", model="lateral",
                          fixed={"CYp": aero.CYp})  # fmt: skip
    params = run_summary(catalog, res.run_id)["parameters"]
    if positions:
        assert params["accel_position"] == list(ACCEL)
        for k in LATERAL:
            assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k
    else:
        assert params["accel_position"] is None
        assert abs(res.estimates["CYb"] / aero.CYb - 1) > 0.15
        # the explicit argument does the same as the definition's table
        res2 = run_derivatives(catalog, "type=dutch_roll,aileron_roll", model="lateral",
                               fixed={"CYp": aero.CYp}, accel_position=ACCEL)  # fmt: skip
        assert res2.estimates["CYb"] == pytest.approx(aero.CYb, rel=0.05)


def test_accelerations_at_cg_inverts_the_sensor_model():
    """Noise-free: the specific force at a sensor (ftdb.sim.sensors) moved back to the CG
    equals the CG's but for the smoothed differentiation's error, largest at the input steps
    (0.1-s window: RMS below 5 % of the lever-arm term, itself above 0.05 m/s^2; the job's
    0.2-s default gives 7-10 % here, on noisy data less noise in the angular accelerations)."""
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    cmd = {"da": lambda t: sim.inputs.doublet(t, t0=1.0, dt=0.8, amplitude=0.05),
           "de": lambda t: sim.inputs.doublet(t, t0=4.0, dt=0.5, amplitude=0.03)}  # fmt: skip
    pos = (1.5, -0.4, 0.6)
    res = sim.simulate(ac, tp, duration=10.0, inputs=cmd, dt=0.005, rate=50.0,
                       sensors=SensorModel(accel_position=pos))  # fmt: skip
    _, m = res.measured["fast"]
    sig = {k: np.asarray(m[k], float) for k in ("p", "q", "r", "ax", "ay", "az")}
    out = accelerations_at_cg(Maneuver(res.t, sig, "s"), pos, window_s=0.1)

    def rms(x):
        return float(np.sqrt(np.mean(x**2)))

    for k in ("ax", "ay", "az"):
        true = np.asarray(res.true[k], float)
        arm = rms(sig[k] - true)
        assert arm > 0.05, k  # the lever arm matters in this maneuver
        assert rms(out[k] - true) < 0.05 * arm, (k, rms(out[k] - true), arm)
    same = accelerations_at_cg(Maneuver(res.t, sig, "s"), (0.0, 0.0, 0.0))
    assert np.array_equal(same["ay"], sig["ay"])


@pytest.mark.parametrize("aircraft", ["ftdb-light", "ftdb-jet"])
def test_demo_definition_positions_match_the_demo_profile(aircraft):
    """The demo aircraft definitions' [sensor_positions] (read by the derivatives job) are the
    built-in profile's [positions] (read at ingest for the vanes) and the simulation's."""
    import tomllib

    from ftdb.sim.definition import aircraft_toml
    from ingest.profiles import builtin_profiles, load_profile

    prof = load_profile(builtin_profiles()[aircraft])
    pos = sensor_positions(aircraft)
    text = aircraft_toml(sim.get_aircraft(aircraft), pos)
    table = tomllib.loads(text)["sensor_positions"]
    for sensor, xyz in pos.items():
        assert tuple(table[sensor]) == tuple(xyz) == prof.position(sensor), sensor


def test_demo_method_from_turbulence_flags():
    """The demo uses filter error where segmentation flagged turbulence, with the reason."""
    from analysis.jobs.derivatives import _demo_method

    assert _demo_method([1, 2], [[], ["trim_not_steady"]], False)[0] == "oe"
    method, why = _demo_method([1, 2], [[], ["trim_not_steady", "turbulence"]], False)
    assert method == "fem" and "maneuver(s) 2" in why
    method, why = _demo_method([1, 2], [["turbulence"], None], True)
    assert method == "oe" and "quick" in why and "maneuver(s) 1" in why
