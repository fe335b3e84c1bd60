"""The lateral model against the 6-DOF simulator (issue 19): equations and a joint estimate.

The built-in lateral model's state and output equations, fed the simulator's noise-free
signals and true derivatives, reproduce the simulator's p', r' and ay to rounding (the same
rigid-body equations, Ixz coupling included) and beta' to 0.3 % of its spread (the model
leaves out 1/cos(beta) and tan(beta) V'/V, second order in beta; the reference is a central
difference). A rudder doublet and an aileron doublet analysed together separate Clb from Clp,
which a rudder-only Dutch roll cannot (correlation 1.000 on ftdb-light).
"""

from __future__ import annotations

import numpy as np
import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.estimation.models import get_model  # noqa: E402
from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.sim.sensors import ChannelError, SensorModel, demo_errors  # noqa: E402
from tests.catalog_fill import add_maneuver_record, sim_aircraft_definition  # noqa: E402

UNITS = {"alpha": "rad", "beta": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s",
         "phi": "rad", "theta": "rad", "ay": "m/s^2", "da": "rad", "dr": "rad",
         "qbar": "Pa", "vtas": "m/s"}  # fmt: skip
PAIRS = ("Clb/Clp", "Cnb/Cnp")


def _inputs(aileron: bool) -> dict:
    if aileron:
        return {"da": lambda t: sim.inputs.doublet(t, t0=1.0, dt=0.6, amplitude=0.05)}
    return {"dr": lambda t: sim.inputs.doublet(t, t0=1.0, dt=0.8, amplitude=0.06)}


def _configuration(ac, name: str):
    return next(c for c in ac.configurations if c.name == name)


@pytest.mark.parametrize("aircraft", ["ftdb-light", "ftdb-jet"])
def test_lateral_equations_match_the_simulator(aircraft):
    ac = sim.get_aircraft(aircraft)
    tp = sim.trim(ac, altitude=1500.0 if aircraft == "ftdb-light" else 5000.0,
                  vtas=60.0 if aircraft == "ftdb-light" else 170.0)  # fmt: skip
    u = {**_inputs(False), "da": lambda t: sim.inputs.doublet(t, t0=6.0, dt=0.6, amplitude=0.05)}
    res = sim.simulate(ac, tp, duration=12.0, inputs=u, dt=0.01, rate=50.0)
    tr = {k: np.asarray(v, float) for k, v in res.true.items() if np.ndim(v) == 1}
    assert np.degrees(np.max(np.abs(tr["beta"]))) > 2.0  # a real Dutch roll
    cfg = _configuration(ac, "clean")
    c = {"s": ac.s, "b": ac.b, "mass": float(np.mean(tr["mass"])), "ix": cfg.ix, "iy": cfg.iy,
         "iz": cfg.iz, "ixz": cfg.ixz}  # fmt: skip
    m = get_model("lateral")
    p = m.values() | {k: v for k, v in ac.aero_for("clean").as_dict().items()
                      if k in m.parameter_names}  # fmt: skip
    x = np.stack([tr[k] for k in ("beta", "p", "r", "phi")], -1)
    sig = {k: tr[k] for k in ("vtas", "qbar", "alpha", "theta", "q", "da", "dr")}
    xd = m.state_fn(x, sig, p, c)
    y = m.output_fn(x, xd, sig, p, c)

    def rel(a, b):
        return float(np.sqrt(np.mean((a - b)[2:-2] ** 2)) / np.std(b))

    assert rel(xd[:, 1], tr["pdot"]) < 1e-9
    assert rel(xd[:, 2], tr["rdot"]) < 1e-9
    assert rel(y[:, m.outputs.index("ay")], tr["ay"]) < 1e-9
    assert rel(xd[:, 0], np.gradient(tr["beta"], res.t)) < 3e-3


def _fly(catalog, name: str, aileron: bool, seed: int) -> None:
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    errors = {k: ChannelError(noise=e.noise) for k, e in demo_errors().items()}
    res = sim.simulate(ac, tp, duration=10.0, inputs=_inputs(aileron), dt=0.01, rate=50.0,
                       seed=seed, sensors=SensorModel(errors=errors))  # fmt: skip
    _, m = res.measured["fast"]
    ch = {k: np.asarray(m[k], float) for k in UNITS if k in m}
    ch["alpha"], ch["beta"] = (np.asarray(m[f"{k}_vane"], float) for k in ("alpha", "beta"))
    ch["qbar"], ch["vtas"] = (np.asarray(res.true[k], float) for k in ("qbar", "vtas"))
    add_maneuver_record(catalog, "ftdb-light", name, res.t, ch, UNITS,
                        "dutch_roll" if not aileron else "aileron_roll")  # fmt: skip


def _correlated(res) -> list[str]:
    return [p for p in PAIRS if any("correlation" in w and p in w for w in res.warnings)]


def test_dutch_roll_with_aileron_doublet_separates_roll_terms(catalog):
    """Dutch roll alone: Clb/Clp and Cnb/Cnp correlated > 0.95 and the run says so; with an
    aileron doublet at the same condition Clb/Clp no longer warns (Cnb/Cnp may: Cnp is small
    on the light aircraft) and the SEs of Clb and Cnb shrink by more than half. (Not asserted:
    every z within 2. These flights are simulated at a 0.01 s step: a command step reaches
    the actuator between two 50 Hz samples, and the integration with interpolated inputs
    leaves Clp -0.2 %, Clda -0.1 % (<= 1 SE; docs/models.md, "Integration accuracy").)"""
    d = sim_aircraft_definition("ftdb-light", "I")
    d["predicted"] = sim.get_aircraft("ftdb-light").to_definition()["predicted"]
    catalog.add_aircraft(d)
    _fly(catalog, "DR", False, 5)
    _fly(catalog, "AD", True, 6)
    alone = run_derivatives(catalog, [1], model="lateral", store_series=False)
    assert _correlated(alone) == list(PAIRS), alone.warnings
    both = run_derivatives(catalog, [1, 2], model="lateral", store_series=False)
    assert "Clb/Clp" not in _correlated(both), both.warnings
    assert {"Clda", "Cnda"} <= set(both.std_errors)  # the aileron moves: estimated
    for k in ("Clb", "Clp", "Cnb"):
        assert both.std_errors[k] < 0.5 * alone.std_errors[k], k
