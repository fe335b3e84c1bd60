"""Sorties: one continuous record of transitions, trims and maneuvers, with exact truth.

A SortiePlan is a list of legs (flight condition + configuration + maneuvers). fly_sortie
starts trimmed at the first leg; before each maneuver the autopilot holds trim for
``trim_time`` seconds, then the maneuver design (ftdb.sim.maneuvers) takes over, then the
autopilot recovers to the leg condition. Between legs it climbs/descends, accelerates and
changes configuration (flaps/gear blend over ``config_time``). Fuel burns from thrust.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ftdb.sim.aircraft import AircraftModel, Configuration
from ftdb.sim.autopilot import Autopilot
from ftdb.sim.dynamics import inertia_of, make_rhs, run
from ftdb.sim.linear import modes
from ftdb.sim.maneuvers import ManeuverDesign, design
from ftdb.sim.sensors import SensorModel
from ftdb.sim.simulate import as_turbulence, channels, rng_streams
from ftdb.sim.trim import TrimPoint, trim
from ftdb.sim.turbulence import Turbulence, dryden_gusts

CONTROL_KEYS = ("de", "da", "dr", "throttle")


@dataclass(frozen=True)
class ManeuverSpec:
    """A maneuver to fly: ``kind`` (a key of ftdb.sim.maneuvers.DESIGNS) and its options."""

    kind: str
    options: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class Leg:
    """A flight condition (altitude [m], true airspeed [m/s]), configuration and maneuvers."""

    altitude: float
    vtas: float
    config: str = "clean"
    maneuvers: tuple[str | ManeuverSpec, ...] = ()


@dataclass(frozen=True)
class SortiePlan:
    """A sortie: legs flown in order, wind (NED, m/s), timing and sidecar metadata."""

    name: str
    legs: tuple[Leg, ...]
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    trim_time: float = 6.0
    heading: float = 0.0
    date: str = "2026-03-02"
    crew: tuple[str, ...] = ()
    notes: str = ""
    config_time: float = 10.0
    max_duration: float = 3600.0


@dataclass(frozen=True)
class Segment:
    """A piece of the record: kind transition | trim | maneuver | recovery, times [s]."""

    t_start: float
    t_end: float
    kind: str
    maneuver_type: str
    label: str


@dataclass(frozen=True)
class ManeuverTruth:
    """What was flown: vocabulary keys, times [s], trim condition, configuration, design."""

    index: int
    leg: int
    kind: str
    maneuver_type: str
    input_type: str
    axis: str
    t_start: float
    t_end: float
    input_start: float
    input_end: float
    config: str
    flight_condition: dict[str, float]
    trim: dict[str, Any]
    parameters: dict[str, Any]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return _jsonable(asdict(self))


@dataclass(frozen=True)
class SortieResult:
    """t [s], true channels (SI), measured groups, maneuvers, segments and truth dict."""

    t: np.ndarray
    true: dict[str, np.ndarray]
    measured: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]
    maneuvers: tuple[ManeuverTruth, ...]
    segments: tuple[Segment, ...]
    truth: dict[str, Any] = field(default_factory=dict)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.floating | np.integer):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def flight_condition(tp: TrimPoint, cfg: Configuration) -> dict[str, float]:
    """Flight-condition keys of docs/domain.md section 2 at a trim point (SI)."""
    return {
        "altitude": tp.altitude, "vtas": tp.vtas, "vcas": tp.vcas, "veas": tp.veas,
        "mach": tp.mach, "qbar": tp.qbar, "alpha": tp.alpha, "theta": tp.theta, "nz": tp.nz,
        "mass": tp.mass, "cg_mac": cfg.cg_mac, "throttle": tp.throttle, "de": tp.de,
        "thrust": tp.thrust, "heading": tp.psi,
    }  # fmt: skip


def _shifted(fn, t_p: float):
    """fn(tau, ...) as a function of absolute time t = t_p + tau."""

    def g(t, *args):
        return fn(t - t_p, *args)

    return g


class _Flight:
    """Mutable state of a sortie being flown (used by fly_sortie only)."""

    def __init__(self, ac: AircraftModel, plan: SortiePlan, gust, dt: float, every: int):
        self.ac, self.plan, self.dt, self.every = ac, plan, dt, every
        self.rhs = make_rhs(ac, wind_ned=plan.wind, fuel_burn=True)
        leg = plan.legs[0]
        self.cfg = ac.config(leg.config)
        tp = trim(ac, altitude=leg.altitude, vtas=leg.vtas, config=leg.config,
                  psi=plan.heading)  # fmt: skip
        self.x = list(tp.state(plan.wind))
        self.a = list(tp.controls)
        self.aero = ac.aero_for(self.cfg).as_tuple()
        self.inertia = inertia_of(self.cfg)
        self.t, self.k = 0.0, 0
        self.gust = gust
        self.pieces: list[dict[str, np.ndarray]] = []
        self.blends: list[tuple[float, float, Configuration, Configuration]] = []
        self.segments: list[Segment] = []
        self.maneuvers: list[ManeuverTruth] = []
        light = ac.name == "ftdb-light"
        self.climb, self.descent = (2.5, 4.0) if light else (10.0, 15.0)  # m/s
        self.accel = 0.4 if ac.name == "ftdb-light" else 0.8

    def steps(self, duration: float) -> int:
        return max(1, int(round(duration / (self.dt * self.every)))) * self.every

    def phase(self, commands, duration: float, *, on_step=None, params=None) -> None:
        n = self.steps(duration)
        if self.gust is not None and 2 * (self.k + n) + 1 > len(self.gust):
            raise RuntimeError("sortie longer than plan.max_duration")
        g = None if self.gust is None else self.gust[2 * self.k : 2 * (self.k + n) + 1]
        out = run(
            self.ac, self.rhs, self.x, self.a, n_steps=n, dt=self.dt, commands=commands,
            aero=self.aero, inertia=self.inertia, params=params, gust=g, every=self.every,
            t0=self.t, on_step=on_step,
        )  # fmt: skip
        self.pieces.append(out)
        self.x, self.a = list(out["x_end"]), list(out["act_end"])
        self.aero = tuple(out["aero_end"])
        self.k += out["steps"]
        self.t = self.k * self.dt

    def ref_trim(self, h: float, v: float, cfg: str) -> TrimPoint:
        return trim(self.ac, altitude=h, vtas=v, config=cfg, mass=self.x[12], psi=self.x[8])

    def goto(self, h: float, v: float, cfg_name: str, kind: str, label: str) -> None:
        """Climb/descend, change speed and configuration, then settle (autopilot)."""
        ac, t_s = self.ac, self.t
        h0, v0 = self.x[11], self.vtas()
        rate = self.climb if h > h0 else self.descent
        th = abs(h - h0) / rate
        tv = abs(v - v0) / self.accel
        sh, sv = math.copysign(rate, h - h0), math.copysign(self.accel, v - v0)
        new = ac.config(cfg_name)
        params = None
        tc = 0.0
        if new.name != self.cfg.name:
            if new.loading() != self.cfg.loading():
                raise ValueError(f"{self.cfg.name} -> {new.name}: loading differs in flight")
            old_a = np.asarray(ac.aero_for(self.cfg).as_tuple())
            new_a = np.asarray(ac.aero_for(new).as_tuple())
            tc = self.plan.config_time
            # extend flaps/gear after slowing down, retract them before speeding up
            t_b = t_s + (tv if (new.flaps_deg, new.gear) > (self.cfg.flaps_deg, self.cfg.gear)
                         else 0.0)  # fmt: skip
            self.blends.append((t_b, tc, self.cfg, new))
            new_t = tuple(new_a)

            def params(k, t, x, _o=old_a, _n=new_a, _t=new_t, _i=self.inertia):
                b = (t - t_b) / tc
                if b >= 1.0:
                    return _t, _i
                return tuple(_o + max(b, 0.0) * (_n - _o)), _i

            self.cfg = new
        ref = self.ref_trim(h, v, cfg_name)
        ap = Autopilot(
            ac, ref, dt=self.dt, wind_ned=self.plan.wind,
            h_ref=lambda t: h0 + sh * min(max(t - t_s, 0.0), th),
            hdot_ref=lambda t: sh if t - t_s < th else 0.0,
            v_ref=lambda t: v0 + sv * min(max(t - t_s, 0.0), tv),
            psi_ref=self.x[8], max_climb=rate * 1.5,
        )  # fmt: skip
        t_ramp = max(th, tv + tc)

        tol = 1.0 if self.gust is None else 15.0  # turbulence: settle to its own level

        def settled(k, t, x, a) -> bool:
            if t - t_s < t_ramp + 10.0:
                return False
            u, vv, w = ap.airspeed(x)
            vt = math.sqrt(u * u + vv * vv + w * w)
            hdot = self.hdot(x)
            rates = max(abs(x[3]), abs(x[4]), abs(x[5]))
            return (abs(x[11] - h) < 0.5 * tol and abs(vt - v) < 0.05 * tol
                    and abs(hdot) < 0.05 * tol and rates < 1e-3 * tol
                    and abs(x[6]) < 3e-3 * tol)  # fmt: skip

        self.phase(ap, t_ramp + (240.0 if self.gust is None else 60.0), on_step=settled,
                   params=params)  # fmt: skip
        self.segments.append(Segment(t_s, self.t, kind, "other", label))
        self.hold_target = (h, v, cfg_name)

    def hold(self, duration: float, label: str) -> None:
        h, v, cfg = self.hold_target
        t_s = self.t
        ref = self.ref_trim(h, v, cfg)
        ap = Autopilot(self.ac, ref, dt=self.dt, wind_ned=self.plan.wind, psi_ref=self.x[8])
        self.phase(ap, duration)
        self.segments.append(Segment(t_s, self.t, "trim", "trim", label))

    def vtas(self, x: Sequence[float] | None = None) -> float:
        x = self.x if x is None else x
        wn, we, wd = self.plan.wind
        phi, th, psi = x[6], x[7], x[8]
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
        sp, cp = math.sin(psi), math.cos(psi)
        u = x[0] - (ct * cp * wn + ct * sp * we - st * wd)
        v = x[1] - ((sf * st * cp - cf * sp) * wn + (sf * st * sp + cf * cp) * we + sf * ct * wd)
        w = x[2] - ((cf * st * cp + sf * sp) * wn + (cf * st * sp - sf * cp) * we + cf * ct * wd)
        return math.sqrt(u * u + v * v + w * w)

    @staticmethod
    def hdot(x: Sequence[float]) -> float:
        u, v, w, phi, th = x[0], x[1], x[2], x[6], x[7]
        return (u * math.sin(th) - v * math.cos(th) * math.sin(phi)
                - w * math.cos(th) * math.cos(phi))  # fmt: skip

    def _stopper(self, stop, t_p: float):
        def on_step(k, t, x, a) -> bool:
            return stop(t - t_p, self.vtas(x), x[11])

        return on_step

    def maneuver(self, spec: ManeuverSpec, index: int, leg: int) -> None:
        ac = self.ac
        tp = trim(ac, altitude=self.x[11], vtas=self.vtas(), config=self.cfg.name,
                  mass=self.x[12], psi=self.x[8])  # fmt: skip
        des: ManeuverDesign = design(spec.kind, ac, tp, modes(ac, tp), **dict(spec.options))
        t_m = self.t
        for ph in des.phases:
            t_p = self.t
            n = self.steps(ph.duration)
            tau = np.arange(n + 1) * self.dt
            kw = dict(ph.autopilot)
            for key in ("nz_cmd", "phi_cmd"):
                if key in kw:
                    kw[key] = _shifted(kw[key], t_p)
            kw.setdefault("throttle_fixed", self.a[3])
            ins = {CONTROL_KEYS.index(k): np.asarray(f(tau), float) for k, f in ph.inputs.items()}
            ap = Autopilot(ac, tp, dt=self.dt, wind_ned=self.plan.wind, base=list(self.a),
                           inputs=ins, psi_ref=tp.psi, h_ref=tp.altitude, v_ref=tp.vtas,
                           **kw)  # fmt: skip
            stop = None if ph.stop is None else self._stopper(ph.stop, t_p)
            self.phase(ap, ph.duration, on_step=stop)
        self.segments.append(Segment(t_m, self.t, "maneuver", des.maneuver_type, des.kind))
        self.maneuvers.append(
            ManeuverTruth(
                index=index,
                leg=leg,
                kind=des.kind,
                maneuver_type=des.maneuver_type,
                input_type=des.input_type,
                axis=des.axis,
                t_start=t_m,
                t_end=self.t,
                input_start=t_m + des.input_start,
                input_end=t_m + des.input_end,
                config=self.cfg.name,
                flight_condition=flight_condition(tp, self.cfg),
                trim=tp.as_dict(),
                parameters=_jsonable(des.parameters),
            )  # fmt: skip
        )


def fly_sortie(
    aircraft: AircraftModel | str,
    plan: SortiePlan,
    *,
    seed: int = 0,
    turbulence: Turbulence | float | bool | None = False,
    sensors: SensorModel | None = None,
    dt: float = 0.02,
    rate: float = 50.0,
) -> SortieResult:
    """Fly a whole sortie; return the continuous record and the truth of every maneuver.

    dt [s]: RK4 step (0.02 s default: fast, and the RK4 error stays far below sensor noise);
    rate [Hz]: output rate; turbulence as in simulate (Dryden gusts frozen at the first leg's
    airspeed); sensors: the measured record is produced only if a SensorModel is given.
    """
    if isinstance(aircraft, str):
        from ftdb.sim.fleet import get_aircraft

        aircraft = get_aircraft(aircraft)
    ac = aircraft
    every = int(round(1.0 / (rate * dt)))
    if every < 1 or abs(every * rate * dt - 1.0) > 1e-6:
        raise ValueError(f"rate {rate} Hz must be 1/(integer * dt)")
    rng_turb, rng_sens = rng_streams(seed)
    turb = as_turbulence(turbulence)
    n_max = int(plan.max_duration / dt)
    gust = None
    if turb is not None:
        gust = dryden_gusts(turb, vtas=plan.legs[0].vtas, dt=dt / 2, n=2 * n_max + 1,
                            rng=rng_turb)  # fmt: skip
    f = _Flight(ac, plan, gust, dt, every)
    cfg0 = f.cfg
    index = 0
    for li, leg in enumerate(plan.legs):
        if li == 0:
            f.hold_target = (leg.altitude, leg.vtas, leg.config)
        else:
            f.goto(leg.altitude, leg.vtas, leg.config, "transition", f"leg {li}")
        for m in leg.maneuvers:
            spec = ManeuverSpec(m) if isinstance(m, str) else m
            f.hold(plan.trim_time, f"trim before {spec.kind}")
            f.maneuver(spec, index, li)
            index += 1
            f.goto(leg.altitude, leg.vtas, leg.config, "recovery", f"recovery {spec.kind}")
    f.hold(plan.trim_time, "final trim")
    # assemble the record
    keys = ("t", "x", "act", "aero", "inertia")
    out = {k: np.concatenate([p[k] for p in f.pieces]) for k in keys}
    last = f.pieces[-1]
    for k in keys:
        end = np.asarray(last[f"{k}_end"]).reshape(1, *out[k].shape[1:])
        out[k] = np.concatenate([out[k], end])
    t = out["t"]
    g = None if gust is None else gust[:: 2 * every][: len(t)]
    df = np.full(len(t), math.radians(cfg0.flaps_deg))
    gear = np.full(len(t), float(cfg0.gear))
    sb = np.full(len(t), float(cfg0.speed_brake))
    for t_s, tc, old, new in f.blends:
        sel = t >= t_s
        b = np.clip((t[sel] - t_s) / tc, 0.0, 1.0)
        df[sel] = np.radians(old.flaps_deg + b * (new.flaps_deg - old.flaps_deg))
        gear[sel] = float(old.gear) + b * (float(new.gear) - float(old.gear))
        sb[sel] = float(old.speed_brake) + b * (float(new.speed_brake) - float(old.speed_brake))
    true = channels(ac, out, gust=g, wind_ned=plan.wind, fuel_burn=True,
                    zero_fuel_mass=cfg0.mass - cfg0.fuel, df=df, gear=gear,
                    speed_brake=sb)  # fmt: skip
    measured = {} if sensors is None else sensors.measure(t, true, rate, rng_sens)
    configs = sorted({leg.config for leg in plan.legs})
    truth = _jsonable({
        "aircraft": ac.name,
        "sortie": plan.name,
        "date": plan.date,
        "aero": {c: ac.aero_for(c).as_dict() for c in configs},
        "polar": {c: {"cd0": ac.aero_for(c).CD0, "k": ac.aero_for(c).k} for c in configs},
        "configurations": {c: asdict(ac.config(c)) for c in configs},
        "geometry": {"s": ac.s, "b": ac.b, "cbar": ac.cbar},
        "thrust": {"tilt": ac.thrust.tilt, "arm": ac.thrust.arm, "tsfc": ac.thrust.tsfc,
                   "uncertainty": ac.thrust.uncertainty},
        "wind_ned": list(plan.wind),
        "turbulence": None if turb is None else turb.as_dict(),
        "sensors": None if sensors is None else sensors.as_dict(),
        "seed": seed, "dt": dt, "rate": rate,
        "maneuvers": [m.as_dict() for m in f.maneuvers],
        "segments": [asdict(s) for s in f.segments],
    })  # fmt: skip
    return SortieResult(t=t, true=true, measured=measured, maneuvers=tuple(f.maneuvers),
                        segments=tuple(f.segments), truth=truth)  # fmt: skip
