"""Derivatives recovered from the project's nonlinear 6-DOF simulation (ftdb.sim), whose
aerodynamic model is the known truth. The exact flown channels plus seeded white sensor noise
are used (sensor calibration errors are the data-compatibility step's business, not tested
here); poorly identifiable secondary derivatives are fixed at their true values as one would
fix them at predicted values (Klein & Morelli 2006, section 6.x; Jategaonkar 2015, ch. 4)."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import lateral, output_error, short_period
from ftdb import sim
from tests.sim6dof import light_flight


def test_short_period_derivatives_from_6dof():
    noise = {"alpha": np.radians(0.1), "q": np.radians(0.1), "az": 0.03}
    de = {"de": lambda t: sim.inputs.multistep(t, t0=2.0, dt=0.45, amplitude=0.03)}
    man, consts, aero = light_flight(de, 15.0, 1, noise)
    model = short_period(outputs=("alpha", "q", "az"), alpha_dot=True).with_parameters(
        fixed={"CLq": aero.CLq, "Cmadot": aero.Cmadot, "CD0": aero.CD0}
    )
    res = output_error(model, man, consts, bias_free=("q", "az"))
    for k in ("CLa", "Cma", "Cmq", "Cmde"):
        assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k


def test_lateral_derivatives_from_6dof():
    noise = {"beta": np.radians(0.1), "p": np.radians(0.1), "r": np.radians(0.1)}
    noise |= {"phi": np.radians(0.05), "ay": 0.03}
    cmd = {
        "da": lambda t: sim.inputs.multistep(t, t0=1.0, dt=0.5, amplitude=0.05),
        "dr": lambda t: sim.inputs.multistep(t, t0=7.0, dt=0.8, amplitude=0.05),
    }
    man, consts, aero = light_flight(cmd, 16.0, 2, noise)
    model = lateral(absent=("CYda", "Cl0", "Cn0")).with_parameters(fixed={"CYp": aero.CYp})
    res = output_error(model, man, consts, bias_free=("beta", "ay"))
    for k in ("CYb", "Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr"):
        assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k
