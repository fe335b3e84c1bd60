"""Proof of match: fly a database in ftdb's 6-DOF simulator with a maneuver's measured inputs
and compare its outputs with the measured ones (Theil's inequality coefficient per output),
and the modes of the same model (for the JSBSim comparison).

The aircraft is built from its catalog definition (geometry, thrust deck, the configuration's
mass and inertias) with surfaces that follow the commands at once (the measured surface
positions are the inputs). It is trimmed at the maneuver's measured altitude and airspeed with
the database evaluated at the maneuver's alpha and Mach; the measured control deviations from
their initial values are added to the trim controls. Outputs are compared as deviations from
their initial values (mean of the first ``lead`` seconds):

    TIC = sqrt(mean((z - y)^2)) / (sqrt(mean(z^2)) + sqrt(mean(y^2)))

0 is a perfect match, 1 no match (Jategaonkar, *Flight Vehicle System Identification*, 2015,
sec. 11.3).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ftdb.sim.aircraft import (
    AERO_TERMS,
    Actuator,
    AeroModel,
    AircraftModel,
    Configuration,
    ThrustModel,
)

#: Outputs compared per maneuver axis.
OUTPUTS = {"pitch": ("alpha", "q", "theta"), "lateral": ("beta", "p", "r", "phi")}


def aircraft_model(definition: Mapping[str, Any], config: str, aero: Mapping[str, float]
                   ) -> AircraftModel:  # fmt: skip
    """A simulator aircraft from a catalog definition (docs/aircraft.md) flying ``aero`` (every
    term of AERO_TERMS) in configuration ``config``; instantaneous surfaces."""
    g = definition["geometry"]
    th = definition["thrust"]
    cfgs = {c["name"]: c for c in definition.get("configurations", [])}
    if config not in cfgs:
        raise KeyError(f"definition has no configuration {config!r}")
    c = cfgs[config]
    limits = definition.get("limits") or {}
    acts = {}
    for n in ("de", "da", "dr", "throttle"):
        lo, hi = limits.get(n, (-1.0, 1.0) if n != "throttle" else (0.0, 1.0))
        acts[n] = Actuator(tau=0.0, rate_limit=1e6, lower=float(lo), upper=float(hi))
    return AircraftModel(
        name=str(definition["name"]), type="", registration="", hq_class="I",
        s=float(g["s"]), b=float(g["b"]), cbar=float(g["cbar"]), cg_ref=float(c["cg_mac"]),
        aero=AeroModel(**{n: float(aero[n]) for n in AERO_TERMS}),
        thrust=ThrustModel(
            mach=tuple(th["mach"]), altitude=tuple(th["altitude"]),
            throttle=tuple(th["throttle"]),
            thrust=tuple(tuple(tuple(r) for r in p) for p in th["thrust"]),
            tilt=float(th.get("tilt", 0.0)), arm=float(th.get("arm", 0.0)),
        ),
        configurations=(Configuration(
            name=config, mass=float(c["mass"]), cg_mac=float(c["cg_mac"]), ix=float(c["ix"]),
            iy=float(c["iy"]), iz=float(c["iz"]), ixz=float(c.get("ixz") or 0.0), fuel=0.0),),
        actuators=acts,
    )  # fmt: skip


def tic(measured: np.ndarray, model: np.ndarray) -> float:
    """Theil's inequality coefficient of two equally sampled signals (module docstring)."""
    z, y = np.asarray(measured, float), np.asarray(model, float)
    den = math.sqrt(np.mean(z**2)) + math.sqrt(np.mean(y**2))
    return float(math.sqrt(np.mean((z - y) ** 2)) / den) if den > 0 else 0.0


@dataclass(frozen=True)
class Flown:
    """One maneuver flown by one model: time [s from start], per output the measured and
    simulated deviations, their TIC, and the trim used."""

    t: np.ndarray
    measured: dict[str, np.ndarray]
    simulated: dict[str, np.ndarray]
    tic: dict[str, float]
    trim: dict[str, float] = field(default_factory=dict)


def fly_maneuver(
    aircraft: AircraftModel,
    t: np.ndarray,
    controls: Mapping[str, np.ndarray],
    outputs: Mapping[str, np.ndarray],
    *,
    altitude: float,
    vtas: float,
    mass: float | None = None,
    rate: float = 50.0,
    lead: float = 0.5,
) -> Flown:
    """Fly ``aircraft`` from trim at (altitude [m], vtas [m/s]) with the measured control
    deviations (``controls`` de, da, dr [rad] on ``t`` [s]) and compare ``outputs``."""
    from ftdb.sim.simulate import simulate
    from ftdb.sim.trim import trim

    t = np.asarray(t, float) - float(t[0])
    duration = math.floor(t[-1] * rate) / rate
    grid = np.arange(int(round(duration * rate)) + 1) / rate
    tp = trim(aircraft, altitude=altitude, vtas=vtas, config=aircraft.configurations[0].name,
              mass=mass)  # fmt: skip
    early = t <= lead
    inputs = {}
    for n, v in controls.items():
        v = np.asarray(v, float)
        inputs[n] = np.interp(grid, t, v) - float(np.mean(v[early]))
    sim = simulate(aircraft, tp, duration=duration, inputs=inputs, dt=1.0 / (rate * 2), rate=rate)
    meas, model, tics = {}, {}, {}
    for n, z in outputs.items():
        z = np.interp(grid, t, np.asarray(z, float))
        z = z - float(np.mean(z[grid <= lead]))
        y = sim.true[n] - float(np.mean(sim.true[n][grid <= lead]))
        meas[n], model[n], tics[n] = z, y, tic(z, y)
    return Flown(grid, meas, model, tics, {"alpha": tp.alpha, "de": tp.de,
                                           "throttle": tp.throttle, "mach": tp.mach})  # fmt: skip


def model_modes(aircraft: AircraftModel, *, altitude: float, vtas: float) -> dict[str, float]:
    """Short-period and Dutch-roll natural frequencies [rad/s] and damping of the model trimmed
    at (altitude, vtas)."""
    from ftdb.sim.linear import modes
    from ftdb.sim.trim import trim

    tp = trim(aircraft, altitude=altitude, vtas=vtas, config=aircraft.configurations[0].name)
    m = modes(aircraft, tp)
    return {"short_period_wn": m.short_period.omega_n, "short_period_zeta": m.short_period.zeta,
            "dutch_roll_wn": m.dutch_roll.omega_n, "dutch_roll_zeta": m.dutch_roll.zeta,
            "alpha": tp.alpha, "mach": tp.mach}  # fmt: skip


def summarise(per_maneuver: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Mean TIC per output over maneuvers, for the updated and the predicted model."""
    out: dict[str, Any] = {}
    for which in ("updated", "predicted"):
        acc: dict[str, list[float]] = {}
        for m in per_maneuver:
            for n, v in (m.get(which) or {}).get("tic", {}).items():
                acc.setdefault(n, []).append(float(v))
        out[which] = {n: float(np.mean(v)) for n, v in acc.items()}
        allv = [x for v in acc.values() for x in v]
        out[f"{which}_mean"] = float(np.mean(allv)) if allv else math.nan
    return out
