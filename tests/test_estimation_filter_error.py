"""Filter error (turbulence) and stabilised output error (unstable aircraft) against known
truth (Jategaonkar 2015, ch. 5 and section 9.x; Klein & Morelli 2006, ch. 8)."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import EstimationError, output_error
from analysis.estimation.filter_error import filter_error
from analysis.estimation.stabilized import stabilized_output_error
from analysis.estimation.synthetic import (
    AIRCRAFT,
    SHORT_PERIOD_TRUTH,
    short_period_maneuver,
    turbulent_short_period_maneuver,
)

PRIMARY = ("CLa", "Cma", "Cmq", "Cmde")


@pytest.mark.slow
def test_filter_error_removes_turbulence_bias_of_output_error():
    man, model, truth = turbulent_short_period_maneuver(np.random.default_rng(4), duration=14.0)
    oe = output_error(model, man, AIRCRAFT, bias_free=("q",))
    fe = filter_error(model, man, AIRCRAFT, bias_free=("q",), max_iter=25, tol_cost=1e-5)
    err_oe = {k: abs(oe.estimates[k] / truth[k] - 1) for k in PRIMARY}
    err_fe = {k: abs(fe.estimates[k] / truth[k] - 1) for k in PRIMARY}
    for k in PRIMARY:
        assert err_fe[k] < 0.05, (k, err_fe[k])
    # output error is biased by the process noise; filter error is not (Cmq the worst)
    assert max(err_oe.values()) > 2 * max(err_fe.values())
    assert fe.process_noise["alpha"] > 0
    assert fe.gain.shape == (2, 3)


def test_stabilized_output_error_on_unstable_aircraft():
    truth = dict(SHORT_PERIOD_TRUTH, Cma=0.5, Cmq=-8.0)  # statically unstable, lambda ~ +0.7/s
    man, model, _ = short_period_maneuver(
        truth=truth, duration=10.0, noise_scale=0.0, amplitude=np.radians(0.5)
    )
    start = dict(truth, Cma=0.8)
    with pytest.raises(EstimationError):
        output_error(model, man, AIRCRAFT, bias_free=False, start=start)
    res = stabilized_output_error(model, man, AIRCRAFT, gain=5.0, bias_free=False, start=start)
    assert res.method == "stabilized_output_error"
    for k, v in truth.items():
        assert res.estimates[k] == pytest.approx(v, rel=1e-3), k
    with pytest.raises(EstimationError, match="gains"):
        stabilized_output_error(model, man, AIRCRAFT, gain=[1.0, 2.0, 3.0])


@pytest.mark.slow
def test_filter_error_lateral_in_turbulence_converges_monotonically():
    """6-DOF jet (ftdb.sim, 6000 m, 190 m/s) in Dryden turbulence of 1 m/s, aileron then rudder
    doublet, demo sensor noise. The process-noise step of coupled states (p, r) used to
    alternate between two points for ever (no convergence on the demo's turbulent sortie);
    with the joint step halved until L does not rise, L falls at every iteration, the
    estimate converges and the primary derivatives are within 6 % of truth."""
    sim = pytest.importorskip("ftdb.sim")
    from analysis.estimation import AircraftConstants, lateral
    from ftdb.sim.sensors import ChannelError, SensorModel, demo_errors

    ac = sim.get_aircraft("ftdb-jet")
    tp = sim.trim(ac, altitude=6000.0, vtas=190.0)
    dbl = sim.inputs.doublet
    cmd = {"da": lambda t: dbl(t, t0=1.0, dt=1.5, amplitude=np.radians(1.0)),
           "dr": lambda t: dbl(t, t0=8.0, dt=1.0, amplitude=np.radians(2.0))}  # fmt: skip
    errors = {k: ChannelError(noise=e.noise) for k, e in demo_errors().items()}
    res = sim.simulate(ac, tp, duration=16.0, inputs=cmd, dt=0.005, rate=50.0, seed=5,
                       turbulence=1.0, sensors=SensorModel(errors=errors))  # fmt: skip
    _, m = res.measured["fast"]
    sig = {k: np.asarray(m[k], float) for k in ("p", "r", "phi", "theta", "ay", "da", "dr",
                                                  "vtas", "q")}  # fmt: skip
    sig["beta"], sig["alpha"] = np.asarray(m["beta_vane"]), np.asarray(m["alpha_vane"])
    sig["qbar"] = np.asarray(res.true["qbar"], float)
    from analysis.estimation import Maneuver

    g, i = res.truth["geometry"], res.truth["inertia"]
    consts = AircraftConstants(s=g["s"], b=g["b"], cbar=g["cbar"], mass=tp.mass, ix=i["ix"],
                               iy=i["iy"], iz=i["iz"], ixz=i["ixz"])  # fmt: skip
    aero = ac.aero_for("clean")
    model = lateral(absent=("CYp", "CYda", "CY0")).with_parameters(fixed={"CYp": aero.CYp})
    fe = filter_error(model, Maneuver(res.t, sig, "turb"), consts, bias_free=("beta", "ay"))
    assert fe.converged
    costs = [h[0] for h in fe.history]
    assert all(b <= a + 1e-6 * abs(a) for a, b in zip(costs, costs[1:], strict=False)), costs
    for k in ("Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr"):
        assert fe.estimates[k] == pytest.approx(getattr(aero, k), rel=0.06), k
