"""Point-mass simulation of drag maneuvers with a known polar and sensor noise (test truth).

A small, fast stand-in for the project's 6-DOF simulation (``ftdb.sim``): the aircraft flies
a roller coaster, a windup turn, a slowdown or a level acceleration-deceleration under simple
load-factor / bank / throttle laws; the point-mass equations (``pointmass``) are integrated by
fixed-step RK4; the recorded channels (specific forces, alpha, attitudes, rates, air data) are
derived exactly from the states and corrupted with seeded Gaussian noise. The thrust handed to
the analysis is the engine-table value; the thrust acting on the aircraft is that value times
(1 + ``thrust_error``), which models an engine-deck error.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from analysis.polar.data import PolarManeuver
from analysis.polar.pointmass import body_from_ned, body_from_wind, point_mass_rates
from analysis.thrust import ThrustTable
from ftdb import atmosphere as isa

__all__ = [
    "KINDS",
    "PolarAircraft",
    "SensorNoise",
    "SimulatedManeuver",
    "add_noise",
    "default_thrust_table",
    "SIXDOF_KINDS",
    "SixDofManeuver",
    "simulate_6dof_maneuver",
    "simulate_drag_maneuver",
    "thrust_table_of",
]

KINDS = ("roller_coaster", "windup_turn", "slowdown", "level_accel_decel")
G0 = isa.G0


def default_thrust_table() -> ThrustTable:
    """Generic small-jet engine table: 30 kN max at sea level, 5 % idle, 1-sigma 3 %."""
    mach = np.array([0.0, 0.3, 0.6, 0.9])
    alt = np.array([0.0, 3000.0, 6000.0, 9000.0, 12000.0])
    thr = np.array([0.0, 0.5, 1.0])
    sigma = isa.density(alt) / isa.RHO0
    table = (
        30000.0
        * (1.0 + 0.2 * mach)[:, None, None]
        * (sigma**0.7)[None, :, None]
        * (0.05 + 0.95 * thr**1.2)[None, None, :]
    )
    return ThrustTable(
        mach=mach, altitude=alt, setting=thr, thrust=table, uncertainty=0.03, tilt=0.035
    )


@dataclass(frozen=True)
class PolarAircraft:
    """Point-mass aircraft with CL = cl0 + cla alpha and CD = cd0 + k CL^2 (SI, rad)."""

    name: str = "pm-trainer"
    s: float = 21.0
    b: float = 11.0
    mass: float = 5500.0
    cd0: float = 0.022
    k: float = 0.065
    cl0: float = 0.1
    cla: float = 5.0
    thrust: ThrustTable = field(default_factory=default_thrust_table)

    @property
    def aspect_ratio(self) -> float:
        """b^2 / S."""
        return self.b**2 / self.s

    @property
    def tilt(self) -> float:
        """Thrust-line tilt above body x [rad]."""
        return self.thrust.tilt

    @property
    def oswald(self) -> float:
        """True Oswald factor 1 / (pi k AR)."""
        return 1.0 / (math.pi * self.k * self.aspect_ratio)


@dataclass(frozen=True)
class SensorNoise:
    """1-sigma white measurement noise (SI): accelerations, angles, rates, TAS, h, qbar, Mach."""

    accel: float = 0.05
    angle: float = 0.002
    rate: float = 0.002
    vtas: float = 0.3
    h: float = 1.0
    qbar_frac: float = 0.003
    mach: float = 0.001


@dataclass(frozen=True, eq=False)
class SimulatedManeuver:
    """Noisy measured maneuver plus the noise-free truth it came from."""

    data: PolarManeuver
    clean: PolarManeuver
    kind: str
    cl_true: np.ndarray
    cd_true: np.ndarray
    thrust_true: np.ndarray


def _trim_throttle(ac: PolarAircraft, v: float, h: float) -> float:
    rho = float(isa.density(h))
    qs = 0.5 * rho * v * v * ac.s
    cl = ac.mass * G0 / qs
    drag = qs * (ac.cd0 + ac.k * cl * cl)
    mach = v / float(isa.speed_of_sound(isa.temperature(h)))
    lo, hi = 0.0, 1.0
    if ac.thrust.at(mach, h, hi) < drag:
        return 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if ac.thrust.at(mach, h, mid) < drag:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


Law = Callable[[float, np.ndarray], tuple[float, float, float]]


def _laws(kind: str, ac: PolarAircraft, v0: float, h0: float, duration: float) -> Law:
    """Control law (t, state) -> (nz, mu [rad], throttle) for a maneuver kind."""
    thr_trim = _trim_throttle(ac, v0, h0)

    def hold_altitude(x: np.ndarray) -> float:
        v, gamma, h = x[0], x[1], x[2]
        gamma_cmd = -0.3 * (h - h0) / v
        return math.cos(gamma) + v * 1.5 * (gamma_cmd - gamma) / G0

    if kind == "roller_coaster":
        period, amp, t0 = 10.0, 1.0, 2.0
        cycles = max(1, int((duration - 2 * t0) // period))

        def law(t: float, x: np.ndarray) -> tuple[float, float, float]:
            tau = t - t0
            nz = (
                1.0 + amp * math.sin(2 * math.pi * tau / period)
                if 0 <= tau <= cycles * period
                else 1.0
            )
            return nz, 0.0, thr_trim

    elif kind == "windup_turn":
        n_max, t0 = 3.5, 2.0

        def law(t: float, x: np.ndarray) -> tuple[float, float, float]:
            v, gamma, h = x[0], x[1], x[2]
            frac = min(max((t - t0) / (duration - 2 * t0), 0.0), 1.0)
            nz = 1.0 + (n_max - 1.0) * frac
            rho = float(isa.density(h))
            qs = 0.5 * rho * v * v * ac.s
            cl = nz * ac.mass * G0 / qs
            mach = v / float(isa.speed_of_sound(isa.temperature(h)))
            excess = ac.thrust.at(mach, h, thr_trim) - qs * (ac.cd0 + ac.k * cl * cl)
            sg = np.clip(excess / (ac.mass * G0) + 0.3 * (v - v0) / G0, -0.6, 0.3)
            vert = math.cos(gamma) + v * 0.8 * (math.asin(sg) - gamma) / G0
            mu = math.acos(min(max(vert / nz, 0.05), 1.0))
            return nz, mu, thr_trim

    elif kind == "slowdown":

        def law(t: float, x: np.ndarray) -> tuple[float, float, float]:
            return hold_altitude(x), 0.0, 0.0

    elif kind == "level_accel_decel":

        def law(t: float, x: np.ndarray) -> tuple[float, float, float]:
            return hold_altitude(x), 0.0, 1.0 if t < duration / 2 else 0.0

    else:
        raise ValueError(f"unknown maneuver kind {kind!r}; one of {', '.join(KINDS)}")
    return law


_DURATION = {
    "roller_coaster": 24.0,
    "windup_turn": 30.0,
    "slowdown": 90.0,
    "level_accel_decel": 60.0,
}


def simulate_drag_maneuver(
    kind: str,
    *,
    aircraft: PolarAircraft | None = None,
    mach: float = 0.6,
    altitude: float = 6000.0,
    duration: float | None = None,
    rate: float = 25.0,
    noise: SensorNoise | None = None,
    thrust_error: float = 0.0,
    rng: np.random.Generator | None = None,
    name: str | None = None,
) -> SimulatedManeuver:
    """Simulate one drag maneuver from trimmed level flight at ``mach`` and ``altitude`` [m].

    rate: sample rate [Hz]; thrust_error: fractional error of the engine table (true thrust =
    table x (1 + thrust_error)); noise: sensor noise (``SensorNoise()`` by default; pass
    ``SensorNoise(0, 0, 0, 0, 0, 0, 0)`` for none).
    """
    ac = aircraft or PolarAircraft()
    noise = noise if noise is not None else SensorNoise()
    rng = rng if rng is not None else np.random.default_rng(0)
    duration = float(duration if duration is not None else _DURATION.get(kind, 30.0))
    a0 = float(isa.speed_of_sound(isa.temperature(altitude)))
    v0 = mach * a0
    law = _laws(kind, ac, v0, altitude, duration)

    def controls(t: float, x: np.ndarray) -> tuple[float, float, float, float, float]:
        nz, mu, thr = law(t, x)
        rho = float(isa.density(x[2]))
        qs = 0.5 * rho * x[0] ** 2 * ac.s
        alpha = (nz * ac.mass * G0 / qs - ac.cl0) / ac.cla
        m_ = x[0] / float(isa.speed_of_sound(isa.temperature(x[2])))
        thrust = ac.thrust.at(m_, x[2], thr)
        return alpha, mu, rho, thrust, m_

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        alpha, mu, rho, thrust, _ = controls(t, x)
        cl = ac.cl0 + ac.cla * alpha
        t_true = thrust * (1.0 + thrust_error)
        dv, dg, dh = point_mass_rates(
            x[0], x[1], alpha=alpha, cos_mu=math.cos(mu), rho=rho, thrust=t_true,
            mass=ac.mass, cl=cl, cd=ac.cd0 + ac.k * cl * cl, s=ac.s, tilt=ac.tilt,
        )  # fmt: skip
        fl = (0.5 * rho * x[0] ** 2 * ac.s * cl + t_true * math.sin(alpha + ac.tilt)) / ac.mass
        dchi = fl * math.sin(mu) / (x[0] * math.cos(x[1]))
        return np.array([dv, dg, dh, dchi])

    dt = 1.0 / rate
    n = int(round(duration * rate)) + 1
    t = np.arange(n) * dt
    x = np.zeros((n, 4))
    x[0] = [v0, 0.0, altitude, 0.0]
    for i in range(n - 1):
        xi, ti = x[i], t[i]
        k1 = rhs(ti, xi)
        k2 = rhs(ti + dt / 2, xi + dt / 2 * k1)
        k3 = rhs(ti + dt / 2, xi + dt / 2 * k2)
        k4 = rhs(ti + dt, xi + dt * k3)
        x[i + 1] = xi + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    ctrl = np.array([controls(ti, xi) for ti, xi in zip(t, x, strict=True)])
    alpha, mu, rho, thrust, mach_t = (ctrl[:, j] for j in range(5))
    v, gamma, h, chi = x.T
    cl = ac.cl0 + ac.cla * alpha
    cd = ac.cd0 + ac.k * cl * cl
    t_true = thrust * (1.0 + thrust_error)
    qbar = 0.5 * rho * v * v
    qs = qbar * ac.s
    f_w = np.stack(
        [
            (t_true * np.cos(alpha + ac.tilt) - qs * cd) / ac.mass,
            np.zeros(n),
            -(qs * cl + t_true * np.sin(alpha + ac.tilt)) / ac.mass,
        ],
        axis=-1,
    )
    f_b = np.einsum("nij,nj->ni", body_from_wind(alpha), f_w)
    c_bn = body_from_ned(chi, gamma, mu, alpha)
    theta = -np.arcsin(np.clip(c_bn[:, 0, 2], -1, 1))
    phi = np.arctan2(c_bn[:, 1, 2], c_bn[:, 2, 2])
    omega = -np.einsum("nij,nkj->nik", np.gradient(c_bn, dt, axis=0), c_bn)
    p, q, r = omega[:, 2, 1], omega[:, 0, 2], omega[:, 1, 0]

    clean = PolarManeuver(
        name=name or f"{kind}-M{mach:.2f}-h{altitude:.0f}",
        time=t,
        ax=f_b[:, 0],
        ay=f_b[:, 1],
        az=f_b[:, 2],
        alpha=alpha,
        beta=np.zeros(n),
        qbar=qbar,
        mach=mach_t,
        mass=np.full(n, ac.mass),
        thrust=thrust,
        p=p,
        q=q,
        r=r,
        phi=phi,
        theta=theta,
        vtas=v,
        h=h,
    )
    data = add_noise(clean, noise, rng)
    return SimulatedManeuver(
        data=data, clean=clean, kind=kind, cl_true=cl, cd_true=cd, thrust_true=t_true
    )


def add_noise(
    clean: PolarManeuver, noise: SensorNoise, rng: np.random.Generator, name: str | None = None
) -> PolarManeuver:
    """A noisy copy of noise-free maneuver data (white Gaussian, seeded ``rng``)."""
    n = clean.n

    def noisy(arr: np.ndarray, sigma: float) -> np.ndarray:
        return arr + sigma * rng.standard_normal(n) if sigma > 0 else arr.copy()

    return PolarManeuver(
        name=name or clean.name,
        time=clean.time,
        ax=noisy(clean.ax, noise.accel),
        ay=noisy(clean.channel("ay", 0.0), noise.accel),
        az=noisy(clean.az, noise.accel),
        alpha=noisy(clean.alpha, noise.angle),
        beta=noisy(clean.channel("beta", 0.0), noise.angle),
        qbar=clean.qbar * (1.0 + noise.qbar_frac * rng.standard_normal(n)),
        mach=noisy(clean.mach, noise.mach),
        mass=clean.mass,
        thrust=clean.thrust,
        p=noisy(clean.channel("p", 0.0), noise.rate),
        q=noisy(clean.channel("q", 0.0), noise.rate),
        r=noisy(clean.channel("r", 0.0), noise.rate),
        phi=noisy(clean.channel("phi", 0.0), noise.angle),
        theta=noisy(clean.channel("theta", 0.0), noise.angle),
        vtas=noisy(clean.channel("vtas"), noise.vtas),
        h=noisy(clean.channel("h"), noise.h),
    )


def thrust_table_of(aircraft: object) -> ThrustTable:
    """The engine table of an ``ftdb.sim`` aircraft model as a ``ThrustTable``."""
    deck = aircraft.thrust  # type: ignore[attr-defined]
    return ThrustTable.from_mapping(
        {
            "mach": deck.mach,
            "altitude": deck.altitude,
            "throttle": deck.throttle,
            "thrust": deck.table(),
            "uncertainty": deck.uncertainty,
            "tilt": deck.tilt,
        }
    )


SIXDOF_KINDS = ("roller_coaster", "windup_turn", "slowdown")  # also level_accel_decel (autopilot)


@dataclass(frozen=True, eq=False)
class SixDofManeuver(SimulatedManeuver):
    """A 6-DOF drag maneuver: noisy data, clean data, flown CL/CD, and the true polar."""

    cd0: float = math.nan
    k: float = math.nan
    s: float = math.nan
    aspect_ratio: float = math.nan
    tilt: float = 0.0


@lru_cache(maxsize=32)
def _fly_open_loop(
    kind: str, aircraft: str, config: str, altitude: float, vtas: float, rate: float
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Open-loop 6-DOF drag maneuver: (t [s], true channels); cached, do not modify."""
    from ftdb.sim import get_aircraft, simulate, trim  # noqa: PLC0415 (heavy, lazy)

    ac = get_aircraft(aircraft)
    tp = trim(ac, altitude=altitude, vtas=vtas, config=config)
    if kind == "roller_coaster":
        duration = 30.0

        def de(t: np.ndarray) -> np.ndarray:
            return -0.03 * np.sin(2 * np.pi * (t - 2.0) / 8.0) * ((t > 2.0) & (t < 26.0))

        inputs = {"de": de}
    elif kind == "windup_turn":
        duration = 30.0
        tp = trim(
            ac, altitude=altitude, vtas=vtas, config=config,
            turn_rate=G0 * math.tan(math.radians(45.0)) / vtas,
        )  # fmt: skip
        thr0 = tp.throttle
        inputs = {
            "de": lambda t: -0.04 * np.clip((t - 2.0) / 26.0, 0.0, 1.0),
            "da": lambda t: -0.002 * np.clip((t - 2.0) / 5.0, 0.0, 1.0),
            "throttle": lambda t: (1.0 - thr0) * (t > 2.0),
        }
    elif kind == "slowdown":
        duration = 60.0
        de_slow = trim(ac, altitude=altitude, vtas=0.7 * vtas, config=config).de - tp.de
        thr0 = tp.throttle
        inputs = {
            "throttle": lambda t: -thr0 * (t > 1.0),
            "de": lambda t: de_slow * np.clip(t / 55.0, 0.0, 1.0),
        }
    else:
        raise ValueError(f"unknown 6-DOF maneuver kind {kind!r}; one of {SIXDOF_KINDS}")
    res = simulate(ac, tp, duration=duration, inputs=inputs, dt=0.01, rate=rate)
    return res.t, res.true


@lru_cache(maxsize=32)
def _fly_autopilot(
    kind: str, aircraft: str, config: str, altitude: float, vtas: float, rate: float
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The project's maneuver design (ftdb.sim.maneuvers, flown by its autopilot in a one-leg
    sortie): (t [s], true channels) over the maneuver window; cached, do not modify."""
    from ftdb.sim.sortie import Leg, SortiePlan, fly_sortie  # noqa: PLC0415 (heavy, lazy)

    plan = SortiePlan(name=f"polar-{kind}", legs=(Leg(altitude, vtas, config, (kind,)),),
                      trim_time=2.0)  # fmt: skip
    res = fly_sortie(aircraft, plan, rate=rate, dt=0.02)
    m = res.maneuvers[0]
    sel = (res.t >= m.t_start) & (res.t <= m.t_end)
    return res.t[sel] - res.t[sel][0], {k: v[sel] for k, v in res.true.items()}


def simulate_6dof_maneuver(
    kind: str,
    *,
    aircraft: str = "ftdb-jet",
    config: str = "clean",
    altitude: float = 6000.0,
    vtas: float = 180.0,
    rate: float = 25.0,
    source: str = "autopilot",
    noise: SensorNoise | None = None,
    thrust_error: float = 0.0,
    rng: np.random.Generator | None = None,
    name: str | None = None,
) -> SixDofManeuver:
    """Fly a drag maneuver with the project's 6-DOF simulation (``ftdb.sim``) and add noise.

    source ``"autopilot"`` (default): the project's maneuver designs (``ftdb.sim.maneuvers``:
    roller coaster by load-factor tracking, windup turn at constant Mach, slowdown at idle
    and constant altitude, level acceleration-deceleration) flown in a one-leg sortie (fuel
    burns, so mass varies). source ``"open_loop"``: open-loop inputs from trim -
    roller_coaster: elevator sine (0.03 rad, 8 s period, 3 cycles) at trim throttle;
    windup_turn: from a 45 deg banked turn, elevator ramp (-0.04 rad over 26 s), slight
    aileron into the turn, full throttle (Mach stays within about +/- 0.02);
    slowdown: idle throttle with an elevator ramp to the trim elevator of 0.7 V (60 s).
    The channels are the simulation's exact CG values plus white noise (``SensorNoise``);
    the thrust handed to the analysis is the engine table at the flown Mach, altitude and
    throttle divided by (1 + thrust_error), i.e. the deck is in error by ``thrust_error``.
    """
    from ftdb.sim import get_aircraft  # noqa: PLC0415 (heavy, lazy)

    if source not in ("autopilot", "open_loop"):
        raise ValueError(f"source must be 'autopilot' or 'open_loop', not {source!r}")
    fly = _fly_autopilot if source == "autopilot" else _fly_open_loop
    t, tr = fly(kind, aircraft, config, float(altitude), float(vtas), float(rate))
    ac = get_aircraft(aircraft)
    noise = noise if noise is not None else SensorNoise()
    rng = rng if rng is not None else np.random.default_rng(0)
    table = thrust_table_of(ac)
    thrust_deck = table(tr["mach"], tr["h"], tr["throttle"]) / (1.0 + thrust_error)
    clean = PolarManeuver(
        name=name or f"6dof-{kind}-{aircraft}-h{altitude:.0f}-v{vtas:.0f}",
        time=t,
        ax=tr["ax"], ay=tr["ay"], az=tr["az"], alpha=tr["alpha"], beta=tr["beta"],
        qbar=tr["qbar"], mach=tr["mach"], mass=tr["mass"], thrust=thrust_deck,
        p=tr["p"], q=tr["q"], r=tr["r"], phi=tr["phi"], theta=tr["theta"],
        vtas=tr["vtas"], h=tr["h"],
    )  # fmt: skip
    aero = ac.aero_for(config)
    return SixDofManeuver(
        data=add_noise(clean, noise, rng),
        clean=clean,
        kind=kind,
        cl_true=tr["CL"],
        cd_true=tr["CD"],
        thrust_true=tr["thrust"],
        cd0=aero.CD0,
        k=aero.k,
        s=ac.s,
        aspect_ratio=ac.b**2 / ac.s,
        tilt=ac.thrust.tilt,
    )
