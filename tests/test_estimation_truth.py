"""Derivative estimates of the job layer against the 6-DOF simulator's truth (issue 19).

A 10-s short period (elevator 3-2-1-1) and a 12-s Dutch roll (rudder doublet, aileron still)
of ftdb-light (clean, 1500 m, 60 m/s), flown by ftdb.sim with the demo sensors' white noise;
the aircraft definition carries the demo [predicted] database (truth x (1 + 3..15 %)). Each
estimated derivative must lie within 2 of its reported standard errors of the truth. Before
issue 19 the short period left CLq, CLadot out (0): CLde came out -40 % (z about -15).
"""

from __future__ import annotations

import numpy as np
import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.runs import run_summary  # noqa: E402
from ftdb.sim.sensors import ChannelError, SensorModel, demo_errors  # noqa: E402
from tests.catalog_fill import add_maneuver_record, sim_aircraft_definition  # noqa: E402

UNITS = {"alpha": "rad", "beta": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s",
         "phi": "rad", "theta": "rad", "ay": "m/s^2", "az": "m/s^2", "de": "rad", "da": "rad",
         "dr": "rad", "qbar": "Pa", "vtas": "m/s"}  # fmt: skip
AIRCRAFT = "ftdb-light"


def _definition(predicted: dict | None = None) -> dict:
    d = sim_aircraft_definition(AIRCRAFT, "I")
    pred = sim.get_aircraft(AIRCRAFT).to_definition()["predicted"]
    d["predicted"] = pred if predicted is None else predicted
    return d


def _fly(catalog, name: str, kind: str, seed: int) -> None:
    """One maneuver of ``kind`` ('short_period' or 'dutch_roll') as a catalog record."""
    ac = sim.get_aircraft(AIRCRAFT)
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    errors = {k: ChannelError(noise=e.noise) for k, e in demo_errors().items()}
    if kind == "short_period":
        u = {"de": lambda t: sim.inputs.multistep(t, t0=1.0, dt=0.35, amplitude=0.03)}
        duration = 10.0
    else:
        u = {"dr": lambda t: sim.inputs.doublet(t, t0=1.0, dt=0.8, amplitude=0.06)}
        duration = 12.0
    res = sim.simulate(ac, tp, duration=duration, inputs=u, dt=0.01, rate=50.0, seed=seed,
                       sensors=SensorModel(errors=errors))  # fmt: skip
    _, m = res.measured["fast"]
    ch = {k: np.asarray(m[k], float) for k in UNITS if k in m}
    ch["alpha"], ch["beta"] = (np.asarray(m[f"{k}_vane"], float) for k in ("alpha", "beta"))
    ch["qbar"], ch["vtas"] = (np.asarray(res.true[k], float) for k in ("qbar", "vtas"))
    add_maneuver_record(catalog, AIRCRAFT, name, res.t, ch, UNITS, kind)


def _z(res, truth) -> dict[str, float]:
    return {k: (v - truth[k]) / res.std_errors[k] for k, v in res.estimates.items()
            if k in truth and not k.endswith("0")}  # fmt: skip


def test_short_period_estimates_within_two_standard_errors(catalog):
    """CLa, CLde, Cma, Cmq, Cmde within 2 SE of truth with CLq, CLadot, Cmadot fixed at the
    prediction and its 20 % uncertainty in the bounds; with them left out (the old model)
    CLde is biased by many standard errors."""
    catalog.add_aircraft(_definition())
    _fly(catalog, "SP", "short_period", 3)
    truth = sim.get_aircraft(AIRCRAFT).aero_for("clean").as_dict()
    res = run_derivatives(catalog, [1], model="short_period")
    z = _z(res, truth)
    assert set(z) == {"CLa", "CLde", "Cma", "Cmq", "Cmde"}
    assert all(abs(v) < 2.0 for v in z.values()), z
    run = run_summary(catalog, res.run_id)
    assert set(run["parameters"]["predicted_fixed"]) == {"CLq", "CLadot", "Cmadot", "CD0", "CDa"}
    noise_only = run["result"]["std_errors_noise_only"]
    # Cmadot's uncertainty (1.6 per rad) is most of Cmq's: the short period sees Cmq + Cmadot
    assert res.std_errors["Cmq"] > 3.0 * noise_only["Cmq"]
    assert run["status"] == "done", run["result"].get("warnings")
    old = run_derivatives(catalog, [1], model="short_period", absent=("CLq", "CLadot"))
    assert _z(old, truth)["CLde"] < -5.0


def test_dutch_roll_estimates_within_two_standard_errors(catalog):
    """The aileron does not move: Clda, Cnda are fixed at the prediction and the aileron held
    at its mean (its sensor noise is no input); CYp at the prediction. Every estimated
    derivative within 2 SE of truth."""
    catalog.add_aircraft(_definition())
    _fly(catalog, "DR", "dutch_roll", 1)
    truth = sim.get_aircraft(AIRCRAFT).aero_for("clean").as_dict()
    res = run_derivatives(catalog, [1], model="lateral")
    z = _z(res, truth)
    assert {"CYb", "Clb", "Clp", "Cnb", "Cnr", "Cndr"} <= set(z)
    assert not {"Clda", "Cnda", "CYp"} & set(z)
    assert all(abs(v) < 2.0 for v in z.values()), z
    priors = run_summary(catalog, res.run_id)["parameters"]["priors"]
    assert priors["unexcited_inputs"] == {"da": ["Clda", "Cnda"]}


def test_missing_prediction_warns_and_names_the_terms(catalog):
    """An aircraft without [predicted]: the terms the model fixes there are left out, and
    the run says so (status warn, the terms named)."""
    catalog.add_aircraft(_definition(predicted={}))
    _fly(catalog, "SP", "short_period", 3)
    res = run_derivatives(catalog, [1], model="short_period")
    (w,) = [w for w in res.warnings if "[predicted]" in w]
    assert w.startswith("CLq, CLadot, CD0, CDa, Cmadot: the model fixes them at the aircraft's")
    assert run_summary(catalog, res.run_id)["status"] == "warn"
