"""Derivatives job with control-position sensor biases (issue 5): a constant error in the
measured aileron, rudder or elevator position is a constant moment (Clda * bias is a Cl0).
Truth: ftdb.sim 6-DOF (ftdb-jet clean, 6000 m, 190 m/s), exact flown channels plus seeded
white noise, controls offset by about 20 % of the input amplitude."""

from __future__ import annotations

import numpy as np
import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from tests.catalog_fill import add_maneuver_record, sim_aircraft_definition  # noqa: E402

DEG = np.pi / 180.0
UNITS = {"beta": "rad", "p": "rad/s", "r": "rad/s", "phi": "rad", "ay": "m/s^2", "da": "rad",
         "dr": "rad", "de": "rad", "qbar": "Pa", "vtas": "m/s", "alpha": "rad", "theta": "rad",
         "q": "rad/s", "az": "m/s^2", "thrust": "N"}  # fmt: skip
# white noise 1-sigma of the demo's sensors (ftdb.sim.sensors.demo_sensors)
NOISE = {"beta": 0.05 * DEG, "p": 0.05 * DEG, "r": 0.05 * DEG, "q": 0.05 * DEG,
         "phi": 0.03 * DEG, "ay": 0.02, "az": 0.03, "alpha": 0.05 * DEG,
         "da": 0.02 * DEG, "dr": 0.02 * DEG, "de": 0.02 * DEG}  # fmt: skip
AILERON, RUDDER = 0.5 * DEG, 2.0 * DEG  # doublet amplitudes
# 20 % of each amplitude; signs such that the rolling moments of the two biases do not
# cancel after the sideslip has balanced their yawing moments (Clb/Cnb)
BIAS = {"da": -0.1 * DEG, "dr": -0.4 * DEG}
LATERAL = ("CYb", "Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr")


def _definition() -> dict:
    return sim_aircraft_definition("ftdb-jet", "II")


def _fly(catalog, name: str, inputs: dict, duration: float, mtype: str, bias: dict, seed: int):
    ac = sim.get_aircraft("ftdb-jet")
    tp = sim.trim(ac, altitude=6000.0, vtas=190.0, config="clean")
    res = sim.simulate(ac, tp, duration=duration, inputs=inputs, dt=0.005, rate=50.0, seed=seed)
    rng = np.random.default_rng(seed)
    ch = {k: np.asarray(res.true[k], float) for k in UNITS}
    for k, s in NOISE.items():
        ch[k] = ch[k] + s * rng.standard_normal(ch[k].size)
    for k, b in bias.items():
        ch[k] = ch[k] + b
    add_maneuver_record(catalog, "ftdb-jet", name, res.t, ch, UNITS, mtype)


@pytest.fixture
def lateral_pair(catalog):
    catalog.add_aircraft(_definition())
    da = {"da": lambda t: sim.inputs.doublet(t, t0=1.0, dt=1.5, amplitude=AILERON)}
    dr = {"dr": lambda t: sim.inputs.doublet(t, t0=1.0, dt=1.0, amplitude=RUDDER)}
    _fly(catalog, "A1", da, 10.0, "aileron_roll", BIAS, 1)
    _fly(catalog, "R1", dr, 15.0, "dutch_roll", BIAS, 2)
    return catalog, sim.get_aircraft("ftdb-jet").aero_for("clean")


def test_lateral_derivatives_with_control_biases(lateral_pair):
    catalog, aero = lateral_pair
    res = run_derivatives(catalog, "type=dutch_roll,aileron_roll", model="lateral",
                          fixed={"CYp": aero.CYp})  # fmt: skip
    for k in LATERAL:
        assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k
    # the per-maneuver moment biases are the control biases' moments; CY0 is not in the model,
    # so the side force of the biases, CY0 = -CYdr bias_dr, appears as a sideslip shift
    # d = CY0 / CYb, which moves Cl0 by -Clb d and Cn0 by -Cnb d (tolerance 20 %: noise)
    cy0 = -(aero.CYda * BIAS["da"] + aero.CYdr * BIAS["dr"])
    cl0 = -(aero.Clda * BIAS["da"] + aero.Cldr * BIAS["dr"]) - aero.Clb * cy0 / aero.CYb
    cn0 = -(aero.Cnda * BIAS["da"] + aero.Cndr * BIAS["dr"]) - aero.Cnb * cy0 / aero.CYb
    assert len(res.maneuver_constants) == 2
    for c in res.maneuver_constants.values():
        assert c["Cl0"] == pytest.approx(cl0, rel=0.2)
        assert c["Cn0"] == pytest.approx(cn0, rel=0.2)
    from ftdb.runs import run_summary

    params = run_summary(catalog, res.run_id)["parameters"]
    assert params["moment_biases"] == ["Cl0", "Cn0"]
    assert "CY0" in params["absent"] and "Cl0" not in params["absent"]


def test_lateral_without_moment_biases_is_biased(lateral_pair):
    """The former default (Cl0, Cn0 left out) on the same data: Clda off by far more than 5 %
    (shows that the data above exercise the biases)."""
    catalog, aero = lateral_pair
    res = run_derivatives(catalog, "type=dutch_roll,aileron_roll", model="lateral",
                          fixed={"CYp": aero.CYp}, absent=("CYp", "CYda", "Cl0", "Cn0"),
                          moment_biases=())  # fmt: skip
    assert abs(res.estimates["Clda"] / aero.Clda - 1) > 0.2


def test_short_period_with_elevator_bias(catalog):
    """An elevator-position bias of 20 % of the 3211 amplitude is absorbed by the shared CL0
    and Cm0 (free by default), the same offset on every maneuver."""
    catalog.add_aircraft(_definition())
    aero = sim.get_aircraft("ftdb-jet").aero_for("clean")
    amp = 0.5 * DEG
    for i in range(2):
        de = {"de": lambda t, i=i: sim.inputs.multistep(t, t0=1.0, dt=0.35 + 0.05 * i,
                                                          amplitude=amp)}  # fmt: skip
        _fly(catalog, f"S{i}", de, 10.0, "short_period", {"de": 0.2 * amp}, 10 + i)
    res = run_derivatives(catalog, "type=short_period", model="short_period",
                          fixed={"CLq": aero.CLq})  # fmt: skip
    for k in ("CLa", "Cmde"):
        assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k


def test_cli_moment_biases_option(lateral_pair, capsys):
    """`--moment-biases` of `ftdb analyze derivatives` and `ftdb analyze batch`: names, or
    'none' for shared terms; the run parameters record what was estimated per maneuver."""
    import json

    from ftdb.runs import run_summary
    from tests.test_estimation_job import _cli

    catalog, _ = lateral_pair
    q = "type=dutch_roll,aileron_roll"
    code, out, err = _cli(capsys, "analyze", "derivatives", "-m", q, "--model", "lateral",
                          "--moment-biases", "Cl0", "--json")  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    assert run_summary(catalog, data["run_id"])["parameters"]["moment_biases"] == ["Cl0"]
    assert all(set(c) == {"Cl0", "Cl0_std"} for c in data["maneuver_constants"].values())
    assert "Cn0" in data["estimates"]  # shared again
    code, out, err = _cli(capsys, "analyze", "derivatives", "-m", q, "--model", "lateral",
                          "--moment-biases", "none", "--json")  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    assert run_summary(catalog, data["run_id"])["parameters"]["moment_biases"] == []
    assert data["maneuver_constants"] == {} and {"Cl0", "Cn0"} <= set(data["estimates"])
    code, out, err = _cli(capsys, "analyze", "batch", "-m", q, "--model", "lateral",
                          "--moment-biases", "none", "--json")  # fmt: skip
    assert code == 0, err
    items = json.loads(out)["items"]
    assert len(items) == 2 and all(i["status"] == "done" for i in items)
    for i in items:
        assert run_summary(catalog, i["run_id"])["parameters"]["moment_biases"] == []
    code, _, err = _cli(capsys, "analyze", "derivatives", "-m", q, "--model", "lateral",
                        "--method", "ee", "--moment-biases", "Cl0")  # fmt: skip
    assert code == 1 and "need method oe" in err
