"""Small linear aircraft models for predicting a design's response (perturbations about trim).

Two models, both in body axes, SI units, angles in rad, built from nondimensional derivatives
per rad (docs/domain.md section 6; rates nondimensionalised q cbar/(2V), p b/(2V), r b/(2V)):

* longitudinal short period with pitch attitude, states (alpha, q, theta), input de;
  alpha' = q - qbar S/(m V) dCL + g/V sin(gamma0) (dtheta - dalpha) (speed held constant),
  q' = qbar S cbar / Iy dCm, theta' = q; outputs alpha, q, theta and the normal load factor
  increment nz = qbar S dCL / (m g).
  dCL = CLa alpha + CLq qhat + CLadot alphadot_hat + CLde de (Cm alike).
* longitudinal with speed (when the trim terms CL0, Cm0, CD0, k and thrust are known:
  :class:`SpeedTerms`), states (vtas, alpha, q, theta), input de, throttle fixed: the
  numerical Jacobian at trim of
  V' = (T cos(alpha + sigma) - qbar S CD) / m - g sin(theta - alpha),
  alpha' = q - (qbar S CL + T sin(alpha + sigma)) / (m V) + g cos(theta - alpha) / V,
  q' = (qbar S cbar Cm + arm T) / Iy, theta' = q, with CD = CD0 + k CL^2 and
  T = T0 + dT/dV (V - V0); outputs vtas, alpha, q, theta, nz. It adds the phugoid coupling a
  long multistep excites (Stevens & Lewis, sec. 3.7 and 4.4).
* lateral-directional, states (beta, p, r, phi), inputs da, dr;
  beta' = qbar S/(m V) CY + p sin(alpha0) - r cos(alpha0) + g/V cos(theta0) phi,
  [Ix -Ixz; -Ixz Iz] (p', r') = qbar S b (Cl, Cn), phi' = p + tan(theta0) r;
  outputs beta, p, r, phi and the lateral load factor ny = qbar S CY / (m g).

Stevens & Lewis, *Aircraft Control and Simulation*, ch. 4; Klein & Morelli (2006), ch. 3.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

__all__ = [
    "LATERAL_DERIVATIVES",
    "LONGITUDINAL_DERIVATIVES",
    "AircraftModel",
    "Airframe",
    "FlightCondition",
    "LinearModel",
    "SpeedTerms",
    "lateral_model",
    "longitudinal_model",
    "model_from_aircraft",
]

G0 = 9.80665  # m/s^2

LONGITUDINAL_DERIVATIVES = ("CLa", "CLq", "CLadot", "CLde", "Cma", "Cmq", "Cmadot", "Cmde")
LATERAL_DERIVATIVES = (
    "CYb", "CYp", "CYr", "CYda", "CYdr",
    "Clb", "Clp", "Clr", "Clda", "Cldr",
    "Cnb", "Cnp", "Cnr", "Cnda", "Cndr",
)  # fmt: skip


@dataclass(frozen=True)
class Airframe:
    """Reference area ``s`` [m^2], span ``b`` [m], chord ``cbar`` [m], ``mass`` [kg],
    inertias ``ix``, ``iy``, ``iz``, ``ixz`` [kg m^2]."""

    s: float
    b: float
    cbar: float
    mass: float
    ix: float
    iy: float
    iz: float
    ixz: float = 0.0


@dataclass(frozen=True)
class FlightCondition:
    """Trim: true airspeed ``vtas`` [m/s], dynamic pressure ``qbar`` [Pa], angle of attack
    ``alpha0`` [rad] and pitch attitude ``theta0`` [rad] (None: level flight, theta0 = alpha0)."""

    vtas: float
    qbar: float
    alpha0: float = 0.0
    theta0: float | None = None
    g: float = G0

    @property
    def theta(self) -> float:
        """Trim pitch attitude [rad]."""
        return self.alpha0 if self.theta0 is None else self.theta0


@dataclass(frozen=True, eq=False)
class LinearModel:
    """Continuous linear model x' = A x + B u, y = C x + D u (perturbations about trim)."""

    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray

    def discrete(self, ts: float) -> tuple[np.ndarray, np.ndarray]:
        """Zero-order-hold discretisation (Phi, Gamma) for sample interval ``ts`` [s]."""
        n, m = self.b.shape
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = self.a, self.b
        e = expm(big * ts)
        return e[:n, :n], e[:n, n:]

    def simulate(self, u: np.ndarray, sample_rate: float) -> np.ndarray:
        """Outputs y (n, n_outputs) for held inputs ``u`` (n, n_inputs), starting from trim."""
        u = np.asarray(u, dtype=float).reshape(len(u), len(self.inputs))
        phi, gam = self.discrete(1.0 / sample_rate)
        bu = u @ gam.T
        x = _modal_recursion(phi, bu)
        if x is None:  # defective or ill-conditioned modes: plain recursion
            x = np.zeros((u.shape[0], len(self.states)))
            for k in range(1, u.shape[0]):
                x[k] = phi @ x[k - 1] + bu[k - 1]
        return x @ self.c.T + u @ self.d.T

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A [1/s]."""
        return np.linalg.eigvals(self.a)

    def with_actuators(self, tau: Mapping[str, float]) -> LinearModel:
        """The model driven through first-order actuators delta' = (delta_c - delta) / tau.

        ``tau`` input name -> time constant [s] (inputs not named, or tau <= 0, act directly).
        The inputs become the commands; one state per lagged input is appended.
        """
        lagged = [j for j, name in enumerate(self.inputs) if tau.get(name, 0.0) > 0.0]
        if not lagged:
            return self
        n, m, k = len(self.states), len(self.inputs), len(lagged)
        a = np.zeros((n + k, n + k))
        b = np.zeros((n + k, m))
        a[:n, :n] = self.a
        b[:n] = self.b
        c = np.hstack([self.c, np.zeros((self.c.shape[0], k))])
        d = self.d.copy()
        for i, j in enumerate(lagged):
            t = float(tau[self.inputs[j]])
            a[:n, n + i] = self.b[:, j]
            b[:n, j] = 0.0
            a[n + i, n + i] = -1.0 / t
            b[n + i, j] = 1.0 / t
            c[:, n + i] = self.d[:, j]
            d[:, j] = 0.0
        states = self.states + tuple(f"{self.inputs[j]}_act" for j in lagged)
        return LinearModel(states, self.inputs, self.outputs, a, b, c, d)


@dataclass(frozen=True)
class SpeedTerms:
    """Trim terms for the longitudinal model with speed: CL0, Cm0, CD0, k (CD = CD0 + k CL^2),
    thrust tilt [rad] above the body x axis, pitching-moment arm [m] (M = arm T) and the
    thrust change with airspeed at fixed throttle ``thrust_dv`` [N/(m/s)]."""

    cl0: float
    cm0: float
    cd0: float
    k: float
    thrust_tilt: float = 0.0
    thrust_arm: float = 0.0
    thrust_dv: float = 0.0


@dataclass(frozen=True, eq=False)
class AircraftModel:
    """An aircraft at a flight condition: which linear model (``axis`` "longitudinal" or
    "lateral"), its nondimensional derivatives per rad, airframe, trim condition and optional
    first-order actuator time constants [s] by surface name."""

    axis: str
    derivatives: Mapping[str, float]
    airframe: Airframe
    condition: FlightCondition
    actuators: Mapping[str, float] = field(default_factory=dict)
    speed: SpeedTerms | None = None

    def linear(self, overrides: Mapping[str, float] | None = None) -> LinearModel:
        """The linear model, with some derivatives replaced by ``overrides``.

        With :attr:`speed` the longitudinal model includes airspeed; the linearisation point
        (trim alpha, de, thrust) is always that of the nominal derivatives.
        """
        derivs = {**self.derivatives, **(overrides or {})}
        if self.axis == "longitudinal" and self.speed is not None:
            trim = longitudinal_trim(self.derivatives, self.airframe, self.condition, self.speed)
            lin = longitudinal_speed_model(derivs, self.airframe, self.condition, self.speed, trim)
        elif self.axis == "longitudinal":
            lin = longitudinal_model(derivs, self.airframe, self.condition)
        elif self.axis == "lateral":
            lin = lateral_model(derivs, self.airframe, self.condition)
        else:
            raise ValueError("axis must be 'longitudinal' or 'lateral'")
        return lin.with_actuators(self.actuators)


def _modal_recursion(phi: np.ndarray, bu: np.ndarray) -> np.ndarray | None:
    """x_k+1 = Phi x_k + bu_k from x_0 = 0 in modal coordinates (one first-order filter per
    eigenvalue, scipy.signal.lfilter); None when Phi's eigenvectors are ill-conditioned."""
    from scipy.signal import lfilter

    lam, v = np.linalg.eig(phi)
    if np.linalg.cond(v) > 1e6:
        return None
    g = np.linalg.solve(v, bu.T.astype(complex))  # (n, N) modal inputs
    z = np.empty_like(g)
    for i, li in enumerate(lam):
        z[i] = lfilter([0.0, 1.0], [1.0, -li], g[i])
    return (v @ z).real.T


def _get(derivatives: Mapping[str, float], names: tuple[str, ...]) -> dict[str, float]:
    unknown = set(derivatives) - set(names)
    out = {n: float(derivatives.get(n, 0.0)) for n in names}
    out.update({n: float(derivatives[n]) for n in unknown})  # kept, unused by this model
    return out


def longitudinal_model(
    derivatives: Mapping[str, float], airframe: Airframe, condition: FlightCondition
) -> LinearModel:
    """Short-period + pitch-attitude model from nondimensional derivatives per rad."""
    d = _get(derivatives, LONGITUDINAL_DERIVATIVES)
    v, qs = condition.vtas, condition.qbar * airframe.s
    ch = airframe.cbar / (2.0 * v)
    za = qs / (airframe.mass * v)
    mq = qs * airframe.cbar / airframe.iy
    gam = condition.theta - condition.alpha0
    gv = condition.g / v * np.sin(gam)
    # implicit alphadot terms: E x' = A0 x + B0 u
    e = np.eye(3)
    e[0, 0] += za * d["CLadot"] * ch
    e[1, 0] -= mq * d["Cmadot"] * ch
    a0 = np.array(
        [
            [-za * d["CLa"] + gv, 1.0 - za * d["CLq"] * ch, -gv],
            [mq * d["Cma"], mq * d["Cmq"] * ch, 0.0],
            [0.0, 1.0, 0.0],
        ]
    )
    b0 = np.array([[-za * d["CLde"]], [mq * d["Cmde"]], [0.0]])
    a, b = np.linalg.solve(e, a0), np.linalg.solve(e, b0)
    # nz = qbar S dCL / (m g); dCL includes the alphadot term (alphadot = row 0 of x')
    kn = qs / (airframe.mass * condition.g)
    cl_x = np.array([d["CLa"], d["CLq"] * ch, 0.0]) + d["CLadot"] * ch * a[0]
    cl_u = np.array([d["CLde"]]) + d["CLadot"] * ch * b[0]
    c = np.vstack([np.eye(3), kn * cl_x])
    dd = np.vstack([np.zeros((3, 1)), kn * cl_u])
    return LinearModel(("alpha", "q", "theta"), ("de",), ("alpha", "q", "theta", "nz"), a, b, c, dd)


def _long_rhs(
    x: np.ndarray,
    de: float,
    d: Mapping[str, float],
    af: Airframe,
    cond: FlightCondition,
    sp: SpeedTerms,
    t0: float,
) -> np.ndarray:
    """(V', alpha', q', theta', nz) of the longitudinal equations with speed (module doc)."""
    v, alpha, q, theta = x
    rho = 2.0 * cond.qbar / cond.vtas**2
    qs = 0.5 * rho * v * v * af.s
    hc = af.cbar / (2.0 * v)
    g, m = cond.g, af.mass
    thrust = t0 + sp.thrust_dv * (v - cond.vtas)
    cl_1 = sp.cl0 + d["CLa"] * alpha + d["CLq"] * q * hc + d["CLde"] * de
    num = q - (qs * cl_1 + thrust * np.sin(alpha + sp.thrust_tilt)) / (m * v)
    adot = (num + g * np.cos(theta - alpha) / v) / (1.0 + qs * d["CLadot"] * hc / (m * v))
    cl = cl_1 + d["CLadot"] * adot * hc
    cd = sp.cd0 + sp.k * cl * cl
    vdot = (thrust * np.cos(alpha + sp.thrust_tilt) - qs * cd) / m - g * np.sin(theta - alpha)
    cm = sp.cm0 + d["Cma"] * alpha + d["Cmq"] * q * hc + d["Cmadot"] * adot * hc + d["Cmde"] * de
    qdot = (qs * af.cbar * cm + sp.thrust_arm * thrust) / af.iy
    nz = (qs * (cl * np.cos(alpha) + cd * np.sin(alpha)) + thrust * np.sin(sp.thrust_tilt)) / (
        m * g
    )
    return np.array([vdot, adot, qdot, q, nz])


def longitudinal_trim(
    derivatives: Mapping[str, float], airframe: Airframe, cond: FlightCondition, sp: SpeedTerms
) -> tuple[float, float, float]:
    """Level-flight trim (alpha [rad], de [rad], thrust [N]) of the model with speed."""
    from scipy.optimize import fsolve

    d = _get(derivatives, LONGITUDINAL_DERIVATIVES)
    qs = cond.qbar * airframe.s
    cl = airframe.mass * cond.g / qs
    a_guess = (cl - sp.cl0) / d["CLa"] if d["CLa"] else 0.0
    de_guess = -(sp.cm0 + d["Cma"] * a_guess) / d["Cmde"] if d["Cmde"] else 0.0
    t_guess = qs * (sp.cd0 + sp.k * cl * cl)

    def res(z: np.ndarray) -> np.ndarray:
        a, de, t = z
        f = _long_rhs(np.array([cond.vtas, a, 0.0, a]), de, d, airframe, cond, sp, t)
        return np.array([f[0] / cond.g, f[1], f[2]])

    z, _, ok, msg = fsolve(res, [a_guess, de_guess, t_guess], full_output=True, xtol=1e-13)
    if ok != 1 or np.max(np.abs(res(z))) > 1e-8:
        raise ValueError(f"longitudinal trim failed: {msg}")
    return float(z[0]), float(z[1]), float(z[2])


def longitudinal_speed_model(
    derivatives: Mapping[str, float],
    airframe: Airframe,
    condition: FlightCondition,
    speed: SpeedTerms,
    trim: tuple[float, float, float],
) -> LinearModel:
    """Longitudinal model with speed, linearised numerically (central differences) at ``trim``
    = (alpha [rad], de [rad], thrust [N])."""
    d = _get(derivatives, LONGITUDINAL_DERIVATIVES)
    a0, de0, t0 = trim
    x0 = np.array([condition.vtas, a0, 0.0, a0])
    steps = np.array([1e-3 * condition.vtas, 1e-5, 1e-5, 1e-5])
    jx = np.zeros((5, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = steps[i]
        fp = _long_rhs(x0 + e, de0, d, airframe, condition, speed, t0)
        fm = _long_rhs(x0 - e, de0, d, airframe, condition, speed, t0)
        jx[:, i] = (fp - fm) / (2.0 * steps[i])
    h = 1e-5
    fp = _long_rhs(x0, de0 + h, d, airframe, condition, speed, t0)
    fm = _long_rhs(x0, de0 - h, d, airframe, condition, speed, t0)
    ju = ((fp - fm) / (2.0 * h))[:, None]
    c = np.vstack([np.eye(4), jx[4]])
    dd = np.vstack([np.zeros((4, 1)), ju[4:]])
    return LinearModel(
        ("vtas", "alpha", "q", "theta"),
        ("de",),
        ("vtas", "alpha", "q", "theta", "nz"),
        jx[:4],
        ju[:4],
        c,
        dd,
    )


def lateral_model(
    derivatives: Mapping[str, float], airframe: Airframe, condition: FlightCondition
) -> LinearModel:
    """Lateral-directional model (beta, p, r, phi) from nondimensional derivatives per rad."""
    d = _get(derivatives, LATERAL_DERIVATIVES)
    v, qs = condition.vtas, condition.qbar * airframe.s
    bh = airframe.b / (2.0 * v)
    a0, th = condition.alpha0, condition.theta
    yv = qs / (airframe.mass * v)
    row_y = np.array([d["CYb"], d["CYp"] * bh, d["CYr"] * bh, 0.0])
    row_l = qs * airframe.b * np.array([d["Clb"], d["Clp"] * bh, d["Clr"] * bh, 0.0])
    row_n = qs * airframe.b * np.array([d["Cnb"], d["Cnp"] * bh, d["Cnr"] * bh, 0.0])
    bl = qs * airframe.b * np.array([d["Clda"], d["Cldr"]])
    bn = qs * airframe.b * np.array([d["Cnda"], d["Cndr"]])
    inertia = np.array([[airframe.ix, -airframe.ixz], [-airframe.ixz, airframe.iz]])
    pr_x = np.linalg.solve(inertia, np.vstack([row_l, row_n]))
    pr_u = np.linalg.solve(inertia, np.vstack([bl, bn]))
    a = np.zeros((4, 4))
    a[0] = yv * row_y + np.array([0.0, np.sin(a0), -np.cos(a0), condition.g / v * np.cos(th)])
    a[1:3] = pr_x
    a[3] = [0.0, 1.0, np.tan(th), 0.0]
    b = np.zeros((4, 2))
    b[0] = yv * np.array([d["CYda"], d["CYdr"]])
    b[1:3] = pr_u
    kn = qs / (airframe.mass * condition.g)
    c = np.vstack([np.eye(4), kn * row_y])
    dd = np.vstack([np.zeros((4, 2)), kn * np.array([d["CYda"], d["CYdr"]])])
    return LinearModel(
        ("beta", "p", "r", "phi"), ("da", "dr"), ("beta", "p", "r", "phi", "ny"), a, b, c, dd
    )


def model_from_aircraft(
    definition: Mapping,
    *,
    axis: str,
    vtas: float,
    altitude: float,
    configuration: str | None = None,
    alpha0: float | None = None,
    derivatives: Mapping[str, float] | None = None,
    actuators: Mapping[str, float] | None = None,
    speed: bool = True,
) -> AircraftModel:
    """Linear model from a parsed aircraft definition (docs/architecture.md keys).

    ``definition``: the TOML as a dict ([geometry] s, b, cbar; [[configurations]] name, mass,
    ix, iy, iz, ixz; [predicted] derivatives). ``axis`` "longitudinal" or "lateral";
    ``vtas`` [m/s], ``altitude`` [m] (ISA density). ``alpha0`` [rad] defaults to the level-flight
    trim (m g / (qbar S) - CL0) / CLa when CL0 and CLa are predicted, else 0. ``derivatives``
    override the predicted ones (e.g. with estimates); ``actuators`` surface -> first-order
    time constant [s]. With ``speed`` (and CL0, Cm0, the polar cd0/k or CD0/k, and the
    [thrust] table known) the longitudinal model includes airspeed, with dT/dV at the trim
    throttle from the thrust table.
    """
    from ftdb.atmosphere import density

    geo = definition["geometry"]
    configs = list(definition.get("configurations", []))
    if not configs:
        raise ValueError("aircraft definition has no [[configurations]]")
    cfg = configs[0]
    if configuration is not None:
        matches = [c for c in configs if c.get("name") == configuration]
        if not matches:
            raise ValueError(f"no configuration named {configuration!r}")
        cfg = matches[0]
    airframe = Airframe(
        s=float(geo["s"]),
        b=float(geo["b"]),
        cbar=float(geo["cbar"]),
        mass=float(cfg["mass"]),
        ix=float(cfg["ix"]),
        iy=float(cfg["iy"]),
        iz=float(cfg["iz"]),
        ixz=float(cfg.get("ixz", 0.0)),
    )
    pred = {k: float(v) for k, v in definition.get("predicted", {}).items() if _is_number(v)}
    pred.update(derivatives or {})
    qbar = 0.5 * float(density(altitude)) * vtas**2
    if alpha0 is None:
        if "CL0" in pred and pred.get("CLa", 0.0) > 0:
            cl = airframe.mass * G0 / (qbar * airframe.s)
            alpha0 = (cl - pred["CL0"]) / pred["CLa"]
        else:
            alpha0 = 0.0
    if axis not in ("longitudinal", "lateral"):
        raise ValueError("axis must be 'longitudinal' or 'lateral'")
    cond = FlightCondition(vtas=vtas, qbar=qbar, alpha0=float(alpha0))
    terms = _speed_terms(definition, pred, airframe, cond, altitude) if speed else None
    return AircraftModel(
        axis=axis, derivatives=pred, airframe=airframe, condition=cond,
        actuators=dict(actuators or {}), speed=terms,
    )  # fmt: skip


def _speed_terms(
    definition: Mapping, pred: Mapping[str, float], af: Airframe, cond: FlightCondition, h: float
) -> SpeedTerms | None:
    """SpeedTerms from the definition, or None when a term is missing."""
    from scipy.interpolate import RegularGridInterpolator
    from scipy.optimize import brentq

    from ftdb.atmosphere import speed_of_sound, temperature

    polar = definition.get("predicted", {}).get("polar", {})
    cd0 = pred.get("CD0", polar.get("cd0"))
    k = pred.get("k", polar.get("k"))
    th = definition.get("thrust", {})
    if cd0 is None or k is None or "CL0" not in pred or "Cm0" not in pred:
        return None
    base = SpeedTerms(
        cl0=pred["CL0"], cm0=pred["Cm0"], cd0=float(cd0), k=float(k),
        thrust_tilt=float(th.get("tilt", 0.0)), thrust_arm=float(th.get("arm", 0.0)),
    )  # fmt: skip
    if not all(key in th for key in ("mach", "altitude", "throttle", "thrust")):
        return base
    table = RegularGridInterpolator(
        (np.asarray(th["mach"], float), np.asarray(th["altitude"], float),
         np.asarray(th["throttle"], float)),
        np.asarray(th["thrust"], float), bounds_error=False, fill_value=None,
    )  # fmt: skip
    a = float(speed_of_sound(temperature(h)))
    mach = cond.vtas / a
    _, _, t0 = longitudinal_trim(pred, af, cond, base)
    lo, hi = float(min(th["throttle"])), float(max(th["throttle"]))

    def excess(thr: float) -> float:
        return float(table([[mach, h, thr]])[0]) - t0

    if excess(lo) * excess(hi) > 0:
        return base  # trim thrust outside the table: keep dT/dV = 0
    thr = brentq(excess, lo, hi, xtol=1e-10)
    dm = 1e-3
    dt_dm = float(table([[mach + dm, h, thr]])[0] - table([[mach - dm, h, thr]])[0]) / (2 * dm)
    return SpeedTerms(**{**base.__dict__, "thrust_dv": dt_dm / a})


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)
