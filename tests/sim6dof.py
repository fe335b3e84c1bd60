"""Maneuvers of the demo light airplane flown by the 6-DOF simulator (``ftdb.sim``) with white
noise added: the estimators' tests against a model that is not theirs."""

from __future__ import annotations

import numpy as np

from analysis.estimation import AircraftConstants, Maneuver
from ftdb import sim


def light_flight(inputs: dict, duration: float, seed: int, noise: dict[str, float]):
    """The maneuver (true signals plus ``noise`` 1-sigma per channel), the aircraft constants
    and the simulator's clean-configuration aerodynamics (the truth), trimmed at 1500 m and
    60 m/s and sampled at 50 Hz."""
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    res = sim.simulate(ac, tp, duration=duration, inputs=inputs, dt=0.005, rate=50.0, seed=seed)
    g, i = res.truth["geometry"], res.truth["inertia"]
    consts = AircraftConstants(
        s=g["s"], b=g["b"], cbar=g["cbar"], mass=tp.mass, ix=i["ix"], iy=i["iy"], iz=i["iz"],
        ixz=i["ixz"],
    )  # fmt: skip
    rng = np.random.default_rng(seed)
    sig = {k: np.asarray(v, float) for k, v in res.true.items() if np.ndim(v) == 1}
    for k, s in noise.items():
        sig[k] = sig[k] + s * rng.standard_normal(sig[k].size)
    return Maneuver(res.t, sig, f"sim{seed}"), consts, ac.aero_for("clean")
