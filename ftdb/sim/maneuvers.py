"""Maneuver designs: how the pilot/autopilot flies each maneuver of docs/domain.md section 2.

A design is a sequence of phases, each a set of autopilot modes (ftdb.sim.autopilot) plus
open-loop command deviations on the free axes, all functions of the time since the phase
start. Input timing follows docs/domain.md section 9 from the modes of the linearised model at the
maneuver's trim: 3211 step dt = 1.6/omega_sp, doublet dt = 2.3/omega (Klein & Morelli 2006,
ch. 9). Amplitudes aim at a few degrees of alpha, beta or bank (linear range).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ftdb.atmosphere import G0
from ftdb.sim import inputs as sig
from ftdb.sim.aircraft import AircraftModel
from ftdb.sim.linear import Modes
from ftdb.sim.trim import TrimPoint
from ftdb.vocab import AXES, INPUT_TYPES, MANEUVER_TYPES

DEG = math.pi / 180.0
StopFn = Callable[[float, float, float], bool]  # (tau [s], vtas [m/s], h [m]) -> stop


@dataclass(frozen=True)
class Phase:
    """One phase: autopilot keyword arguments, open-loop inputs, maximum duration [s].

    Reference functions in ``autopilot`` take the time since the phase start tau [s].
    ``inputs`` maps "de"/"da"/"dr"/"throttle" to f(tau array) -> command deviation.
    ``stop(tau, vtas, h)`` may end the phase early (checked at output samples).
    """

    duration: float
    autopilot: dict[str, Any] = field(default_factory=dict)
    inputs: dict[str, Callable[[np.ndarray], np.ndarray]] = field(default_factory=dict)
    stop: StopFn | None = None


@dataclass(frozen=True)
class ManeuverDesign:
    """Vocabulary keys, phases, and the designed input window [s from maneuver start]."""

    kind: str
    maneuver_type: str
    input_type: str
    axis: str
    phases: tuple[Phase, ...]
    input_start: float
    input_end: float
    parameters: dict[str, Any]

    def __post_init__(self) -> None:
        if self.maneuver_type not in MANEUVER_TYPES:
            raise ValueError(f"maneuver type {self.maneuver_type!r} not in vocab")
        if self.input_type not in INPUT_TYPES:
            raise ValueError(f"input type {self.input_type!r} not in vocab")
        if self.axis not in AXES:
            raise ValueError(f"axis {self.axis!r} not in vocab")


FREE = {"pitch": "free", "throttle": "fixed", "roll": "free", "yaw": "free"}
HOLD_LAT = {"roll": "heading", "yaw": "coord"}
LEAD = 1.0  # s of frozen controls before every open-loop input


def _alpha_per_de(ac: AircraftModel, tp: TrimPoint) -> float:
    a = ac.aero_for(tp.config)
    return abs(a.Cmde / min(a.Cma, -0.05))


def _alpha_target(ac: AircraftModel, tp: TrimPoint, deg: float, dnz: float) -> float:
    """Alpha excursion [rad]: ``deg`` degrees, or less if that exceeds ``dnz`` of load factor."""
    a = ac.aero_for(tp.config)
    n_alpha = tp.qbar * ac.s * a.CLa / (tp.mass * G0)
    return min(deg * DEG, dnz / n_alpha)


def _roll_power(ac: AircraftModel, tp: TrimPoint) -> float:
    """Steady roll rate per rad of aileron [1/s]: |Clda/Clp| 2V/b."""
    a = ac.aero_for(tp.config)
    return abs(a.Clda / a.Clp) * 2.0 * tp.vtas / ac.b


def short_period(ac, tp, md: Modes, scale=1.0, shape="3211") -> ManeuverDesign:
    """Elevator 3211 (dt = 1.6/omega_sp) or doublet (dt = 2.3/omega_sp), controls frozen."""
    wn = md.short_period.omega_n
    if shape == "3211":
        dt = 1.6 / wn
        amp = scale * _alpha_target(ac, tp, 1.5, 0.35) / _alpha_per_de(ac, tp)
        n_dt, itype = 7, "3211"

        def f(tau):
            return sig.multistep(tau, t0=LEAD, dt=dt, amplitude=amp)
    else:
        dt = 2.3 / wn
        amp = scale * _alpha_target(ac, tp, 2.0, 0.45) / _alpha_per_de(ac, tp)
        n_dt, itype = 2, "doublet"

        def f(tau):
            return sig.doublet(tau, t0=LEAD, dt=dt, amplitude=amp)

    dur = LEAD + n_dt * dt + 6.0
    ph = Phase(dur, {**FREE, **HOLD_LAT}, {"de": f})
    return ManeuverDesign(
        f"short_period_{shape}", "short_period", itype, "pitch", (ph,), LEAD,
        LEAD + n_dt * dt, {"dt": dt, "amplitude": amp, "omega_sp": wn},
    )  # fmt: skip


def phugoid(ac, tp, md: Modes, scale=1.0) -> ManeuverDesign:
    """Elevator pulse (pull, 2 s), then 1.25 phugoid periods free (lateral held)."""
    amp = -scale * _alpha_target(ac, tp, 1.0, 0.25) / _alpha_per_de(ac, tp)
    width = 2.0
    period = md.phugoid.period if math.isfinite(md.phugoid.period) else 60.0
    dur = LEAD + width + min(1.25 * period, 110.0)
    ph = Phase(dur, {**FREE, **HOLD_LAT},
               {"de": lambda tau: sig.pulse(tau, t0=LEAD, width=width, amplitude=amp)})  # fmt: skip
    return ManeuverDesign("phugoid", "phugoid", "pulse", "pitch", (ph,), LEAD, LEAD + width,
                          {"width": width, "amplitude": amp, "period": period})  # fmt: skip


def aileron_doublet(ac, tp, md: Modes, scale=1.0) -> ManeuverDesign:
    """Aileron doublet sized for about 12 deg of bank, all controls otherwise frozen."""
    dt = max(1.0, 1.5 * md.roll.time_constant)
    amp = scale * 12.0 * DEG / (_roll_power(ac, tp) * dt)
    ph = Phase(LEAD + 2 * dt + 6.0, dict(FREE),
               {"da": lambda tau: sig.doublet(tau, t0=LEAD, dt=dt, amplitude=amp)})  # fmt: skip
    return ManeuverDesign("aileron_doublet", "aileron_roll", "doublet", "roll", (ph,), LEAD,
                          LEAD + 2 * dt, {"dt": dt, "amplitude": amp})  # fmt: skip


def bank_to_bank(ac, tp, md: Modes, scale=1.0, bank=30.0) -> ManeuverDesign:
    """Open-loop aileron bank-to-bank to about +/-bank deg; pilot holds altitude with pitch."""
    roll_time = max(2.0, 2.0 * md.roll.time_constant)
    # first-order roll mode: a pulse of length T gives a final bank of p_ss T
    amp = scale * bank * DEG / (_roll_power(ac, tp) * roll_time)
    hold = 3.0
    total = sig.bank_to_bank_duration(roll_time, hold)
    ph = Phase(
        LEAD + total + 5.0,
        {"pitch": "alt", "throttle": "fixed", "roll": "free", "yaw": "free"},
        {"da": lambda tau: sig.bank_to_bank(tau, t0=LEAD, amplitude=amp, roll_time=roll_time,
                                            hold_time=hold)},
    )  # fmt: skip
    return ManeuverDesign("bank_to_bank", "bank_to_bank", "bank_to_bank", "roll", (ph,), LEAD,
                          LEAD + total, {"amplitude": amp, "roll_time": roll_time,
                                         "hold_time": hold, "bank_deg": bank})  # fmt: skip


def dutch_roll(ac, tp, md: Modes, scale=1.0) -> ManeuverDesign:
    """Rudder doublet at dt = 2.3/omega_dr, controls otherwise frozen."""
    wn, zeta = md.dutch_roll.omega_n, md.dutch_roll.zeta
    dt = 2.3 / wn
    amp = scale * (2.5 if tp.vtas < 100 else 2.0) * DEG
    free = min(max(8.0, 2.5 / max(zeta * wn, 1e-3)), 20.0)
    ph = Phase(LEAD + 2 * dt + free, dict(FREE),
               {"dr": lambda tau: sig.doublet(tau, t0=LEAD, dt=dt, amplitude=amp)})  # fmt: skip
    return ManeuverDesign("dutch_roll", "dutch_roll", "doublet", "yaw", (ph,), LEAD,
                          LEAD + 2 * dt, {"dt": dt, "amplitude": amp, "omega_dr": wn})  # fmt: skip


def multisine(ac, tp, md: Modes, scale=1.0, period=20.0) -> ManeuverDesign:
    """Orthogonal Schroeder-phased multisines on de, da, dr (one period), controls frozen."""
    f_max = 1.3 * md.short_period.omega_n / (2.0 * math.pi)
    n_h = max(9, int(f_max * period))
    harm = list(range(1, n_h + 1))
    amps = (
        scale * _alpha_target(ac, tp, 1.0, 0.25) / _alpha_per_de(ac, tp),
        scale * 6.0 * DEG / (_roll_power(ac, tp) * 1.0),
        scale * 2.0 * DEG,
    )
    fns = {}
    for j, key in enumerate(("de", "da", "dr")):
        h_j = harm[j::3]
        fns[key] = (lambda hj, aj: lambda tau: sig.multisine(
            tau, t0=LEAD, period=period, harmonics=hj, amplitude=aj))(h_j, amps[j])  # fmt: skip
    ph = Phase(LEAD + period + 4.0, dict(FREE), fns)
    return ManeuverDesign(
        "multisine", "multisine", "multisine", "multi", (ph,), LEAD, LEAD + period,
        {"period": period, "harmonics": {k: harm[j::3] for j, k in enumerate(("de", "da", "dr"))},
         "amplitudes": dict(zip(("de", "da", "dr"), amps, strict=True))},
    )  # fmt: skip


def roller_coaster(ac, tp, md: Modes, scale=1.0, cycles=2) -> ManeuverDesign:
    """Pull-up / push-over cycles at fixed throttle: nz = 1 + dn cos(w tau) (first a pull).

    The pilot tracks the altitude profile h0 + A (1 - cos w tau), A = dn g / w^2, by load
    factor (feed-forward h'' plus feedback on altitude and climb-rate errors), so the flight
    path stays centred and the speed change stays small.
    """
    fast = tp.vtas >= 100
    dn = scale * (0.8 if fast else 0.6)
    period = 10.0 if fast else 8.0
    w = 2.0 * math.pi / period
    amp = dn * G0 / w**2
    h0, t_start = tp.altitude, 2.0
    wt, zt = 0.6, 0.9

    def nz(tau: float, v: float, h: float, hdot: float, vdot: float) -> float:
        x = tau - t_start
        if 0.0 <= x <= cycles * period:
            hr, hdr, hddr = amp * (1 - math.cos(w * x)), amp * w * math.sin(w * x), \
                amp * w * w * math.cos(w * x)  # fmt: skip
        else:
            hr = hdr = hddr = 0.0
        return 1.0 + (hddr + 2 * zt * wt * (hdr - hdot) + wt * wt * (h0 + hr - h)) / G0

    ph = Phase(t_start + cycles * period + 3.0,
               {"pitch": "nz", "throttle": "fixed", **HOLD_LAT, "nz_cmd": nz})  # fmt: skip
    return ManeuverDesign("roller_coaster", "roller_coaster", "none", "pitch", (ph,), t_start,
                          t_start + cycles * period,
                          {"delta_nz": dn, "period": period, "cycles": cycles,
                           "altitude_amplitude": amp})  # fmt: skip


def windup_turn(ac, tp, md: Modes, scale=1.0, nz_max=None, ramp=30.0) -> ManeuverDesign:
    """Bank ramped so that 1/cos(phi) grows linearly 1 -> nz_max at fixed throttle.

    The pilot pulls nz = 1/cos(phi) corrected by speed error and speed rate (speed held on
    pitch: the aircraft descends as drag grows), so Mach stays nearly constant.
    """
    n_max = nz_max if nz_max is not None else (2.0 if tp.vtas < 100 else 2.5)
    n_max = 1.0 + scale * (n_max - 1.0)
    t_start, hold = 2.0, 3.0
    v0 = tp.vtas
    kv, kvd = 0.16 * v0 / G0**2, 0.64 * v0 / G0**2

    def n_ramp(tau: float) -> float:
        return 1.0 + (n_max - 1.0) * min(max((tau - t_start) / ramp, 0.0), 1.0)

    def nz(tau: float, v: float, h: float, hdot: float, vdot: float) -> float:
        return n_ramp(tau) + kv * (v - v0) + kvd * vdot

    def phi(tau: float, v: float) -> float:
        return math.acos(1.0 / n_ramp(tau))

    ph = Phase(t_start + ramp + hold, {"pitch": "nz", "throttle": "fixed", "roll": "bank",
                                       "yaw": "coord", "nz_cmd": nz, "phi_cmd": phi,
                                       "max_bank": math.radians(72.0)})  # fmt: skip
    return ManeuverDesign("windup_turn", "windup_turn", "ramp", "pitch", (ph,), t_start,
                          t_start + ramp + hold, {"nz_max": n_max, "ramp": ramp})  # fmt: skip


def slowdown(ac, tp, md: Modes, scale=1.0, v_ratio=0.72) -> ManeuverDesign:
    """Idle throttle at constant altitude (pilot holds it) until V < v_ratio V0."""
    v_end = tp.vtas * (1.0 - scale * (1.0 - v_ratio))
    ph = Phase(120.0, {"pitch": "alt", "throttle": "fixed", "throttle_fixed": 0.0, **HOLD_LAT},
               stop=lambda tau, v, h: v < v_end)  # fmt: skip
    return ManeuverDesign("slowdown", "slowdown", "step", "thrust", (ph,), 0.0, 0.0,
                          {"v_start": tp.vtas, "v_end": v_end, "throttle": 0.0})  # fmt: skip


def level_accel_decel(ac, tp, md: Modes, scale=1.0) -> ManeuverDesign:
    """Full throttle at constant altitude to V0 + dV, then idle back to V0."""
    v0 = tp.vtas
    dv = scale * (8.0 if v0 < 100 else 25.0)
    accel = Phase(150.0, {"pitch": "alt", "throttle": "fixed", "throttle_fixed": 1.0,
                          **HOLD_LAT}, stop=lambda tau, v, h: v > v0 + dv)  # fmt: skip
    decel = Phase(150.0, {"pitch": "alt", "throttle": "fixed", "throttle_fixed": 0.0,
                          **HOLD_LAT}, stop=lambda tau, v, h: v < v0)  # fmt: skip
    return ManeuverDesign("level_accel_decel", "level_accel_decel", "step", "thrust",
                          (accel, decel), 0.0, 0.0, {"v_start": v0, "v_top": v0 + dv})  # fmt: skip


DESIGNS: dict[str, Callable[..., ManeuverDesign]] = {
    "short_period_3211": lambda ac, tp, md, scale=1.0: short_period(ac, tp, md, scale, "3211"),
    "short_period_doublet": lambda ac, tp, md, scale=1.0: short_period(
        ac, tp, md, scale, "doublet"
    ),  # fmt: skip
    "phugoid": phugoid,
    "aileron_doublet": aileron_doublet,
    "bank_to_bank": bank_to_bank,
    "dutch_roll": dutch_roll,
    "multisine": multisine,
    "roller_coaster": roller_coaster,
    "windup_turn": windup_turn,
    "slowdown": slowdown,
    "level_accel_decel": level_accel_decel,
}


def design(kind: str, aircraft: AircraftModel, tp: TrimPoint, md: Modes, **options: Any):
    """The ManeuverDesign of ``kind`` (a key of DESIGNS) about trim point tp."""
    try:
        fn = DESIGNS[kind]
    except KeyError:
        raise KeyError(f"unknown maneuver {kind!r}; have {sorted(DESIGNS)}") from None
    return fn(aircraft, tp, md, **options)
