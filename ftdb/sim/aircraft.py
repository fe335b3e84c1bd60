"""Aircraft models for the demo simulation: geometry, mass, aerodynamics, thrust, actuators.

All quantities SI (m, kg, kg m^2, N, rad, s). Aerodynamic derivatives are nondimensional and
per rad, with rates nondimensionalised as p b/(2V), q cbar/(2V), r b/(2V) (docs/domain.md sec. 6).
Control sign conventions are the ftdb canonical ones (ftdb/vocab.py): elevator trailing edge
down positive, aileron right trailing edge down positive, rudder trailing edge left positive.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

AERO_TERMS: tuple[str, ...] = (
    "CL0", "CLa", "CLq", "CLadot", "CLde",
    "CD0", "k",
    "Cm0", "Cma", "Cmq", "Cmadot", "Cmde",
    "CY0", "CYb", "CYp", "CYr", "CYda", "CYdr",
    "Cl0", "Clb", "Clp", "Clr", "Clda", "Cldr",
    "Cn0", "Cnb", "Cnp", "Cnr", "Cnda", "Cndr",
)  # fmt: skip


@dataclass(frozen=True)
class AeroModel:
    """Linear nondimensional aerodynamic model (per rad) with a parabolic drag polar.

    CL = CL0 + CLa a + CLq qhat + CLadot adot cbar/(2V) + CLde de;  CD = CD0 + k CL^2;
    Cm = Cm0 + Cma a + Cmq qhat + Cmadot adot cbar/(2V) + Cmde de;
    CY, Cl, Cn = X0 + Xb b + Xp phat + Xr rhat + Xda da + Xdr dr.
    Force coefficients are resolved to body axes with alpha only (docs/domain.md section 5):
    CX = CL sin a - CD cos a, CZ = -CL cos a - CD sin a.
    """

    CL0: float
    CLa: float
    CLq: float
    CLadot: float
    CLde: float
    CD0: float
    k: float
    Cm0: float
    Cma: float
    Cmq: float
    Cmadot: float
    Cmde: float
    CY0: float
    CYb: float
    CYp: float
    CYr: float
    CYda: float
    CYdr: float
    Cl0: float
    Clb: float
    Clp: float
    Clr: float
    Clda: float
    Cldr: float
    Cn0: float
    Cnb: float
    Cnp: float
    Cnr: float
    Cnda: float
    Cndr: float

    def as_dict(self) -> dict[str, float]:
        """Every term by name (per rad; k dimensionless)."""
        return {name: float(getattr(self, name)) for name in AERO_TERMS}

    def as_tuple(self) -> tuple[float, ...]:
        """Terms in AERO_TERMS order (the layout the dynamics unpack)."""
        return tuple(float(getattr(self, name)) for name in AERO_TERMS)

    def shifted(self, **deltas: float) -> AeroModel:
        """A copy with the given increments added to the named terms."""
        unknown = set(deltas) - set(AERO_TERMS)
        if unknown:
            raise KeyError(f"unknown aerodynamic terms: {sorted(unknown)}")
        return replace(self, **{n: getattr(self, n) + d for n, d in deltas.items()})


@dataclass(frozen=True)
class Configuration:
    """An aircraft configuration: high-lift/gear setting, loading and aerodynamic increments.

    mass [kg] is the take-off mass of a sortie flown in this loading (fuel included),
    cg_mac the CG position as a fraction of the MAC, inertias [kg m^2] about the CG in body
    axes. ``aero_delta`` holds increments on the aircraft's reference AeroModel (e.g. flaps:
    CL0, CD0, Cm0); a CG away from the reference CG shifts the pitching moment terms by
    (cg_mac - cg_ref) times the matching lift terms (see AircraftModel.aero_for).
    """

    name: str
    mass: float
    cg_mac: float
    ix: float
    iy: float
    iz: float
    ixz: float
    fuel: float
    flaps_deg: float = 0.0
    gear: bool = False
    speed_brake: bool = False
    stores: str = "none"
    control_law: str = "direct"
    aero_delta: tuple[tuple[str, float], ...] = ()

    def loading(self) -> tuple[float, ...]:
        """(mass, cg_mac, ix, iy, iz, ixz, fuel); configurations sharing it mix in flight."""
        return (self.mass, self.cg_mac, self.ix, self.iy, self.iz, self.ixz, self.fuel)


@dataclass(frozen=True)
class ThrustModel:
    """Engine deck: thrust [N] on a (mach x altitude x throttle) grid, trilinear interpolation.

    Outside the grid the interpolation extrapolates linearly from the edge cells. ``tilt`` [rad]
    is the thrust line angle above the body x axis, ``arm`` [m] the pitching-moment arm
    (M_thrust = arm * T, positive nose up), ``tsfc`` [kg/(N s)] the fuel flow per newton,
    ``uncertainty`` the 1-sigma fractional uncertainty quoted with the deck.
    """

    mach: tuple[float, ...]
    altitude: tuple[float, ...]
    throttle: tuple[float, ...]
    thrust: tuple[tuple[tuple[float, ...], ...], ...]
    tilt: float = 0.0
    arm: float = 0.0
    tsfc: float = 0.0
    uncertainty: float = 0.05

    def __post_init__(self) -> None:
        shape = np.asarray(self.thrust, dtype=float).shape
        expected = (len(self.mach), len(self.altitude), len(self.throttle))
        if shape != expected:
            raise ValueError(f"thrust table shape {shape} != {expected}")

    def table(self) -> np.ndarray:
        """The thrust table as an array of shape (mach, altitude, throttle) [N]."""
        return np.asarray(self.thrust, dtype=float)

    def __call__(self, mach: Any, altitude: Any, throttle: Any) -> np.ndarray:
        """Thrust [N] at Mach, altitude [m] and throttle [0..1] (arrays broadcast)."""
        m, h, d = np.broadcast_arrays(
            np.asarray(mach, float), np.asarray(altitude, float), np.asarray(throttle, float)
        )
        tab = self.table()
        i, fi = _locate(np.asarray(self.mach), m)
        j, fj = _locate(np.asarray(self.altitude), h)
        k, fk = _locate(np.asarray(self.throttle), d)
        out = np.zeros(m.shape)
        for di, wi in ((0, 1.0 - fi), (1, fi)):
            for dj, wj in ((0, 1.0 - fj), (1, fj)):
                for dk, wk in ((0, 1.0 - fk), (1, fk)):
                    out = out + wi * wj * wk * tab[i + di, j + dj, k + dk]
        return out

    def scalar_function(self):
        """A fast pure-Python thrust(mach, altitude, throttle) -> float (formula of __call__)."""
        mg, hg, dg = list(self.mach), list(self.altitude), list(self.throttle)
        tab = [[list(row) for row in plane] for plane in self.thrust]
        nm, nh, nd = len(mg) - 2, len(hg) - 2, len(dg) - 2

        m0, h0, d0 = mg[0], hg[0], dg[0]
        mn, hn, dn = mg[nm], hg[nh], dg[nd]

        def thrust(mach: float, altitude: float, throttle: float) -> float:
            # locate each coordinate in its grid (clamped cell; linear extrapolation outside)
            if mach <= m0:
                i = 0
            elif mach >= mn:
                i = nm
            else:
                i = bisect_right(mg, mach) - 1
            if altitude <= h0:
                j = 0
            elif altitude >= hn:
                j = nh
            else:
                j = bisect_right(hg, altitude) - 1
            if throttle <= d0:
                k = 0
            elif throttle >= dn:
                k = nd
            else:
                k = bisect_right(dg, throttle) - 1
            fi = (mach - mg[i]) / (mg[i + 1] - mg[i])
            fj = (altitude - hg[j]) / (hg[j + 1] - hg[j])
            fk = (throttle - dg[k]) / (dg[k + 1] - dg[k])
            a0, a1 = tab[i], tab[i + 1]
            r00, r01, r10, r11 = a0[j], a0[j + 1], a1[j], a1[j + 1]
            gk = 1.0 - fk
            c00 = gk * r00[k] + fk * r00[k + 1]
            c01 = gk * r01[k] + fk * r01[k + 1]
            c10 = gk * r10[k] + fk * r10[k + 1]
            c11 = gk * r11[k] + fk * r11[k + 1]
            gj = 1.0 - fj
            return (1.0 - fi) * (gj * c00 + fj * c01) + fi * (gj * c10 + fj * c11)

        return thrust


def _locate(grid: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2)
    return i, (x - grid[i]) / (grid[i + 1] - grid[i])


@dataclass(frozen=True)
class Actuator:
    """First-order actuator: time constant tau [s], rate limit [unit/s], position limits."""

    tau: float
    rate_limit: float
    lower: float
    upper: float


@dataclass(frozen=True)
class AircraftModel:
    """A complete simulated aircraft. Geometry: s [m^2], b [m], cbar [m]."""

    name: str
    type: str
    registration: str
    hq_class: str
    s: float
    b: float
    cbar: float
    cg_ref: float
    aero: AeroModel
    thrust: ThrustModel
    configurations: tuple[Configuration, ...]
    actuators: dict[str, Actuator] = field(default_factory=dict)
    sign_convention: dict[str, str] = field(default_factory=dict)
    predicted_errors: dict[str, float] = field(default_factory=dict)
    sources: str = ""

    def __hash__(self) -> int:
        return hash(self.name)

    @property
    def config_names(self) -> tuple[str, ...]:
        """Names of the configurations, in definition order."""
        return tuple(c.name for c in self.configurations)

    def config(self, name: str) -> Configuration:
        """The configuration called ``name`` (KeyError if none)."""
        for c in self.configurations:
            if c.name == name:
                return c
        raise KeyError(f"{self.name}: no configuration {name!r}; have {self.config_names}")

    def aero_for(self, config: str | Configuration) -> AeroModel:
        """The exact aerodynamic model flown in a configuration (about its CG)."""
        c = self.config(config) if isinstance(config, str) else config
        a = self.aero.shifted(**dict(c.aero_delta))
        dh = c.cg_mac - self.cg_ref
        if dh:
            a = a.shifted(
                Cm0=dh * a.CL0, Cma=dh * a.CLa, Cmq=dh * a.CLq, Cmadot=dh * a.CLadot,
                Cmde=dh * a.CLde,
            )  # fmt: skip
        return a

    def predicted_aero(self, config: str | Configuration = "clean") -> AeroModel:
        """The 'wind-tunnel' prediction: truth times (1 + the aircraft's predicted_errors)."""
        a = self.aero_for(config)
        return replace(
            a, **{n: getattr(a, n) * (1.0 + e) for n, e in self.predicted_errors.items()}
        )

    def to_definition(self) -> dict[str, Any]:
        """The aircraft definition (TOML content, docs/aircraft.md) as a plain dict."""
        pred = self.predicted_aero(self.configurations[0])
        derivs = {n: round(v, 6) for n, v in pred.as_dict().items() if n not in ("CD0", "k")}
        return {
            "name": self.name,
            "type": self.type,
            "registration": self.registration,
            "hq_class": self.hq_class,
            "geometry": {"s": self.s, "b": self.b, "cbar": self.cbar},
            "sign_convention": dict(self.sign_convention),
            "thrust": {
                "mach": list(self.thrust.mach),
                "altitude": list(self.thrust.altitude),
                "throttle": list(self.thrust.throttle),
                "thrust": [[list(r) for r in p] for p in self.thrust.thrust],
                "uncertainty": self.thrust.uncertainty,
                "tilt": self.thrust.tilt,
                "arm": self.thrust.arm,
            },
            "configurations": [
                {
                    "name": c.name,
                    "flaps_deg": c.flaps_deg,
                    "gear": c.gear,
                    "speed_brake": c.speed_brake,
                    "stores": c.stores,
                    "control_law": c.control_law,
                    "mass": c.mass,
                    "cg_mac": c.cg_mac,
                    "ix": c.ix,
                    "iy": c.iy,
                    "iz": c.iz,
                    "ixz": c.ixz,
                }
                for c in self.configurations
            ],
            # actuator position limits, canonical sign convention, SI (rad; throttle 0..1):
            # the saturation flag of the maneuver quality rating reads them
            "limits": {n: [a.lower, a.upper] for n, a in self.actuators.items()},
            "predicted": {
                **derivs,
                "polar": {"cd0": round(pred.CD0, 6), "k": round(pred.k, 6)},
            },
        }


def actuator_step(position: float, command: float, act: Actuator, dt: float) -> float:
    """Position after dt [s]: exact first-order lag, then rate and position limits."""
    if act.tau > 0.0:
        move = (command - position) * (1.0 - math.exp(-dt / act.tau))
    else:
        move = command - position
    lim = act.rate_limit * dt
    move = min(max(move, -lim), lim)
    return min(max(position + move, act.lower), act.upper)


def aero_fields() -> tuple[str, ...]:
    """Names of the AeroModel fields (same as AERO_TERMS)."""
    return tuple(f.name for f in fields(AeroModel))
