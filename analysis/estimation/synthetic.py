"""Known-truth maneuvers for tests, benchmarks and input-design studies.

Data are simulated from the package's own models with known derivatives, then corrupted by
seeded white measurement noise and constant sensor biases (Klein & Morelli 2006, ch. 6 and 9
use the same construction for their examples). Aircraft and derivatives are loosely those of
a light single-engine airplane (Navion-class), SI units.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from analysis.estimation.data import G0, AircraftConstants, Maneuver
from analysis.estimation.models.base import Model
from analysis.estimation.models.model_file import lateral, short_period
from analysis.estimation.simulation import simulate

AIRCRAFT = AircraftConstants(
    s=17.09, b=10.18, cbar=1.74, mass=1247.0, ix=1420.0, iy=4067.0, iz=4786.0, ixz=0.0
)

SHORT_PERIOD_TRUTH = {
    "CL0": 0.30,
    "CLa": 4.60,
    "CLde": 0.36,
    "Cm0": 0.05,
    "Cma": -0.70,
    "Cmq": -12.0,
    "Cmde": -1.10,
}

LATERAL_TRUTH = {
    "CY0": 0.0,
    "CYb": -0.56,
    "CYr": 0.25,
    "CYdr": 0.16,
    "Cl0": 0.0,
    "Clb": -0.074,
    "Clp": -0.41,
    "Clr": 0.107,
    "Clda": -0.134,
    "Cldr": 0.0107,
    "Cn0": 0.0,
    "Cnb": 0.071,
    "Cnp": -0.0575,
    "Cnr": -0.125,
    "Cnda": -0.0035,
    "Cndr": -0.072,
}

SP_NOISE = {"alpha": np.radians(0.1), "q": np.radians(0.2), "az": 0.05, "qdot": np.radians(1.0)}
SP_BIAS = {"alpha": np.radians(0.3), "q": np.radians(0.1), "az": 0.1, "qdot": 0.0}
LAT_NOISE = {
    "beta": np.radians(0.1),
    "p": np.radians(0.2),
    "r": np.radians(0.2),
    "phi": np.radians(0.1),
    "ay": 0.03,
}
LAT_BIAS = {"beta": np.radians(0.2), "p": 0.0, "r": 0.0, "phi": 0.0, "ay": 0.05}


def multistep(t: np.ndarray, t0: float, dt: float, amplitude: float, pattern=(3, -2, 1, -1)):
    """Multistep input [same unit as amplitude]: pattern of signed step lengths in units of
    ``dt`` [s] starting at ``t0`` [s] (default 3211)."""
    u = np.zeros_like(t)
    start = t0
    for k in pattern:
        end = start + abs(k) * dt
        u[(t >= start) & (t < end)] = np.sign(k) * amplitude
        start = end
    return u


def actuator(u: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """First-order actuator lag (time constant ``tau`` [s]) applied to a commanded input."""
    if tau <= 0:
        return u
    a = np.exp(-dt / tau)
    out = np.empty_like(u)
    out[0] = u[0]
    for k in range(1, u.size):
        out[k] = a * out[k - 1] + (1 - a) * u[k]
    return out


def _noisy(
    model: Model,
    t: np.ndarray,
    sig: dict[str, np.ndarray],
    x0: np.ndarray,
    truth: Mapping[str, float],
    noise: Mapping[str, float],
    bias: Mapping[str, float],
    rng: np.random.Generator,
    name: str,
) -> Maneuver:
    m0 = Maneuver(t, sig, name)
    xs, ys = simulate(model, m0, AIRCRAFT, values=truth, x0=x0)
    out = dict(sig)
    for j, o in enumerate(model.outputs):
        out[o] = ys[:, j] + bias.get(o, 0.0) + noise.get(o, 0.0) * rng.standard_normal(t.size)
    for j, s in enumerate(model.state_channels):
        if s not in out:
            out[s] = xs[:, j]
    return Maneuver(t, out, name, {"true_states": xs, "true_outputs": ys})


def short_period_maneuver(
    rng: np.random.Generator | None = None,
    *,
    duration: float = 30.0,
    dt: float = 0.02,
    v: float = 53.0,
    rho: float = 1.1,
    amplitude: float = np.radians(2.0),
    noise_scale: float = 1.0,
    outputs: tuple[str, ...] = ("alpha", "q", "az"),
    truth: Mapping[str, float] | None = None,
    name: str = "sp",
    step_s: float = 0.7,
    start_s: float = 2.0,
    actuator_tau: float = 0.05,
) -> tuple[Maneuver, Model, dict[str, float]]:
    """A 3211 elevator maneuver (through a first-order actuator lag ``actuator_tau`` [s]) of the
    level short-period model with noise and biases.

    Returns (maneuver, model used, truth). ``noise_scale`` 0 gives noise- and bias-free data.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    truth = dict(SHORT_PERIOD_TRUTH if truth is None else truth)
    model = short_period(outputs=outputs, gravity="level")
    qbar = 0.5 * rho * v**2
    a = AIRCRAFT
    cl_trim = a.mass * (a.g or G0) / (qbar * a.s)
    # trim: CL0 + CLa a + CLde de = cl_trim, Cm0 + Cma a + Cmde de = 0
    mat = np.array([[truth["CLa"], truth["CLde"]], [truth["Cma"], truth["Cmde"]]])
    alpha0, de0 = np.linalg.solve(mat, [cl_trim - truth["CL0"], -truth["Cm0"]])
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    cmd = multistep(t, start_s, step_s, amplitude) + multistep(
        t, start_s + 10.0, step_s * 0.6, -0.7 * amplitude, (1, -1)
    )
    de = de0 + actuator(cmd, dt, actuator_tau)
    sig = {"de": de, "qbar": np.full(t.size, qbar), "vtas": np.full(t.size, v)}
    noise = {k: noise_scale * s for k, s in SP_NOISE.items()}
    bias = {k: (s if noise_scale > 0 else 0.0) for k, s in SP_BIAS.items()}
    man = _noisy(model, t, sig, np.array([alpha0, 0.0]), truth, noise, bias, rng, name)
    return man, model, truth


def lateral_maneuver(
    rng: np.random.Generator | None = None,
    *,
    duration: float = 30.0,
    dt: float = 0.02,
    v: float = 53.0,
    rho: float = 1.1,
    alpha0: float = 0.05,
    amplitude: tuple[float, float] = (np.radians(4.0), np.radians(4.0)),
    noise_scale: float = 1.0,
    truth: Mapping[str, float] | None = None,
    name: str = "lat",
    outputs: tuple[str, ...] = ("beta", "p", "r", "phi", "ay"),
    order: str = "aileron_first",
    actuator_tau: float = 0.05,
) -> tuple[Maneuver, Model, dict[str, float]]:
    """Aileron 3211 then rudder doublet (or the reverse) on the lateral model, with noise."""
    rng = rng if rng is not None else np.random.default_rng(0)
    truth = dict(LATERAL_TRUTH if truth is None else truth)
    model = lateral(outputs=outputs)
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    ta, tr = (2.0, 14.0) if order == "aileron_first" else (14.0, 2.0)
    da = actuator(multistep(t, ta, 0.6, amplitude[0]), dt, actuator_tau)
    dr = actuator(multistep(t, tr, 1.0, amplitude[1], (2, -2, 1, -1)), dt, actuator_tau)
    qbar = 0.5 * rho * v**2
    n = t.size
    sig = {
        "da": da,
        "dr": dr,
        "qbar": np.full(n, qbar),
        "vtas": np.full(n, v),
        "alpha": np.full(n, alpha0),
        "theta": np.full(n, alpha0),
    }
    noise = {k: noise_scale * s for k, s in LAT_NOISE.items()}
    bias = {k: (s if noise_scale > 0 else 0.0) for k, s in LAT_BIAS.items()}
    man = _noisy(model, t, sig, np.zeros(4), truth, noise, bias, rng, name)
    return man, model, truth


def turbulent_short_period_maneuver(
    rng: np.random.Generator | None = None,
    *,
    gust_alpha: float = np.radians(0.5),
    corr_time: float = 0.5,
    **kw,
) -> tuple[Maneuver, Model, dict[str, float]]:
    """Short-period maneuver flown through vertical turbulence: a first-order (Dryden-like)
    gust angle alpha_g [rad] with standard deviation ``gust_alpha`` and correlation time
    ``corr_time`` [s] adds to the aerodynamic angle of attack (CL, Cm see alpha + alpha_g), so
    the states carry process noise. Other keywords as ``short_period_maneuver``."""
    rng = rng if rng is not None else np.random.default_rng(0)
    man, model, truth = short_period_maneuver(rng, noise_scale=0.0, **kw)
    dt = man.dt
    a = np.exp(-dt / corr_time)
    g = np.zeros(man.n)
    e = rng.standard_normal(man.n) * gust_alpha * np.sqrt(1 - a**2)
    for k in range(1, man.n):
        g[k] = a * g[k - 1] + e[k]
    base_f, base_h = model.state_fn, model.output_fn

    def f(x, u, p, c):
        xa = x.copy()
        xa[..., 0] = xa[..., 0] + u["alpha_g"]
        xd = base_f(xa, u, p, c)
        xd[..., 0] = xd[..., 0] - 0.0  # kinematics: alpha' = q - ... sees the air-relative angle
        return xd

    def h(x, xdot, u, p, c):
        y = base_h(x + np.stack([u["alpha_g"], 0.0 * u["alpha_g"]], axis=-1), xdot, u, p, c)
        return y

    from dataclasses import replace

    turb = replace(model, state_fn=f, output_fn=h, inputs=(*model.inputs, "alpha_g"))
    sig = {k: man[k] for k in model.inputs}
    sig["alpha_g"] = g
    x0 = np.array([man.meta["true_states"][0, 0], 0.0])
    noisy = _noisy(turb, man.t, sig, x0, truth, SP_NOISE, SP_BIAS, rng, man.name)
    out = {k: v for k, v in noisy.signals.items() if k != "alpha_g"}
    return Maneuver(man.t, out, man.name, {"gust": g}), model, truth
