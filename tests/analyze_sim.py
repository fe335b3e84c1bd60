"""Short-period maneuvers simulated with the estimation model itself
(``analysis.estimation.simulation.simulate``), so the truth is exactly the model's parameters;
white noise added. Used by the ``ftdb analyze`` run-control tests."""

from __future__ import annotations

import numpy as np

from analysis.estimation import Maneuver, get_model
from analysis.estimation.simulation import prepare, simulate
from tests.catalog_fill import sim_aircraft_definition

TRUTH = {"CL0": 0.35, "CLa": 5.2, "CLde": 0.4, "Cm0": 0.02, "Cma": -0.6, "Cmq": -12.0,
         "Cmde": -1.2}  # fmt: skip
UNITS = {"alpha": "rad", "q": "rad/s", "de": "rad", "qbar": "Pa", "vtas": "m/s",
         "theta": "rad", "qdot": "rad/s^2"}  # fmt: skip
NOISE = np.radians(0.1)  # 1-sigma of alpha [rad] and q [rad/s]
AIRCRAFT = "ftdb-light"


def definition() -> dict:
    """The aircraft of the simulated maneuvers (geometry, mass and inertias)."""
    return sim_aircraft_definition(AIRCRAFT, "I")


def constants(d: dict) -> dict[str, float]:
    c, g = d["configurations"][0], d["geometry"]
    return {"s": g["s"], "cbar": g["cbar"], "mass": c["mass"], "iy": c["iy"], "g": 9.80665,
            "thrust_tilt": 0.0}  # fmt: skip


def fly(
    truth: dict[str, float],
    *,
    seed: int,
    step: float = 0.4,
    duration: float = 8.0,
    rate: float = 50.0,
    amplitude: float = 0.03,
    x0: tuple[float, float] = (0.06, 0.0),
    noise: float = NOISE,
    consts: dict[str, float] | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A 3211 elevator input of ``step`` s from t = 1 s: time [s] from 0 and the channels
    (alpha, q with white noise of ``noise``; qdot the model's q derivative with
    white noise of 5 ``noise`` per s); ``consts`` replace the aircraft's constants."""
    mdl = get_model("short_period", outputs=("alpha", "q"))
    t = np.arange(0.0, duration, 1.0 / rate)
    de = np.full_like(t, -0.05)
    start = 1.0
    for s in (3, -2, 1, -1):
        de[(t >= start) & (t < start + step * abs(s))] += amplitude * np.sign(s)
        start += step * abs(s)
    vtas = 60.0 - 0.5 * t  # a slow deceleration: qbar varies, so CL0 and Cm0 are not biases
    sig = {"de": de, "qbar": 0.5 * 1.058 * vtas**2, "vtas": vtas, "theta": 0.05 + 0.005 * t,
           "alpha": np.zeros_like(t), "q": np.zeros_like(t)}  # fmt: skip
    man, c = Maneuver(t, sig, "sim"), consts or constants(definition())
    x, y = simulate(mdl, man, c, values=truth, x0=x0)
    u = prepare(mdl, man, need_outputs=False, constants=c).inputs
    xdot = mdl.state_fn(x, u, mdl.values() | truth, c)  # the exact state derivatives
    rng = np.random.default_rng(seed)
    ch = dict(sig)
    ch["alpha"] = y[:, 0] + noise * rng.standard_normal(t.size)
    ch["q"] = y[:, 1] + noise * rng.standard_normal(t.size)
    ch["qdot"] = np.asarray(xdot[:, 1], dtype=float) + 5 * noise * rng.standard_normal(t.size)
    return t, ch


def within(estimates: dict, std_errors: dict, truth: dict, k: float = 2.0) -> dict:
    """The parameters of ``truth`` farther than ``k`` standard errors from it."""
    return {n: (estimates[n], v, std_errors[n]) for n, v in truth.items()
            if abs(estimates[n] - v) > k * std_errors[n]}  # fmt: skip
