"""The two demo aircraft, ``ftdb-light`` and ``ftdb-jet`` (sources in docs/simulation.md).

Source data are converted to SI here: 1 ft = 0.3048 m, 1 lb = 0.45359237 kg,
1 slug ft^2 = 1.3558179 kg m^2. Aileron terms are sign-converted to the ftdb canonical
convention (right aileron trailing edge down positive), so Cl_da < 0 and Cn_da > 0.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ftdb import atmosphere as isa
from ftdb.sim.aircraft import Actuator, AeroModel, AircraftModel, Configuration, ThrustModel

FT = 0.3048
LB = 0.45359237
SLUGFT2 = 1.3558179483314004
DEG = np.pi / 180.0


def _table(mach, alt, thr, full) -> tuple[tuple[tuple[float, ...], ...], ...]:
    m, h, d = np.meshgrid(np.asarray(mach), np.asarray(alt), np.asarray(thr), indexing="ij")
    tab = full(m, h, d)
    return tuple(tuple(tuple(float(x) for x in row) for row in plane) for plane in tab)


def _light_thrust(m: np.ndarray, h: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Fixed-pitch propeller, 171.5 kW at sea level: T = sigma^1.1 eta P / sqrt(V^2 + Vs^2)."""
    sigma = isa.density(h) / isa.RHO0
    v = m * isa.speed_of_sound(isa.temperature(h))
    power, eta, static = 171.5e3, 0.80, 3200.0
    vs = eta * power / static
    return sigma**1.1 * eta * power / np.sqrt(v**2 + vs**2) * (0.04 + 0.96 * d)


def _jet_thrust(m: np.ndarray, h: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Two turbojets of 12.68 kN static each: T = 25.36 kN sigma^0.8 (1 - 0.35 M + 0.25 M^2)."""
    sigma = isa.density(h) / isa.RHO0
    return 25360.0 * sigma**0.8 * (1.0 - 0.35 * m + 0.25 * m**2) * (0.05 + 0.95 * d)


_THR = (0.0, 0.25, 0.5, 0.75, 1.0)

# Roskam, Airplane Flight Dynamics and Automatic Flight Controls, Part I, Appendix B,
# "Airplane A" (Cessna 182), cruise: 5000 ft, M 0.201, W 2650 lb.
LIGHT_AERO = AeroModel(
    CL0=0.307, CLa=4.41, CLq=3.9, CLadot=1.7, CLde=0.43,
    CD0=0.027, k=0.054,
    Cm0=0.04, Cma=-0.613, Cmq=-12.4, Cmadot=-7.27, Cmde=-1.122,
    CY0=0.0, CYb=-0.393, CYp=-0.075, CYr=0.214, CYda=0.0, CYdr=0.187,
    Cl0=0.0, Clb=-0.0923, Clp=-0.484, Clr=0.0798, Clda=-0.229, Cldr=0.0147,
    Cn0=0.0, Cnb=0.0587, Cnp=-0.0278, Cnr=-0.0937, Cnda=0.0216, Cndr=-0.0645,
)  # fmt: skip

_LIGHT_IX, _LIGHT_IY, _LIGHT_IZ = 948 * SLUGFT2, 1346 * SLUGFT2, 1967 * SLUGFT2
_LIGHT_M = 2650 * LB
_LIGHT_MACH = (0.0, 0.1, 0.2, 0.3)
_LIGHT_ALT = (0.0, 1500.0, 3000.0, 4500.0, 6000.0)
_LIGHT_CLEAN = Configuration(
    "clean", _LIGHT_M, 0.25, _LIGHT_IX, _LIGHT_IY, _LIGHT_IZ, 0.0, fuel=100.0, gear=True
)

LIGHT = AircraftModel(
    name="ftdb-light",
    type="single-engine piston, fixed gear (Cessna 172/182-like)",
    registration="D-EFTL",
    hq_class="I",
    s=174 * FT**2,
    b=35.8 * FT,
    cbar=4.9 * FT,
    cg_ref=0.25,
    aero=LIGHT_AERO,
    thrust=ThrustModel(
        mach=_LIGHT_MACH,
        altitude=_LIGHT_ALT,
        throttle=_THR,
        thrust=_table(_LIGHT_MACH, _LIGHT_ALT, _THR, _light_thrust),
        tilt=0.0,
        arm=0.0,
        tsfc=6.0e-6,
        uncertainty=0.05,
    ),
    configurations=(
        _LIGHT_CLEAN,
        replace(
            _LIGHT_CLEAN,
            name="takeoff",
            flaps_deg=10.0,
            aero_delta=(("CL0", 0.25), ("CD0", 0.010), ("Cm0", -0.03)),
        ),
        replace(
            _LIGHT_CLEAN,
            name="landing",
            flaps_deg=30.0,
            aero_delta=(("CL0", 0.55), ("CD0", 0.045), ("Cm0", -0.07), ("k", 0.004)),
        ),
        Configuration(
            "clean-aft",
            1000.0,
            0.32,
            0.88 * _LIGHT_IX,
            0.9 * _LIGHT_IY,
            0.89 * _LIGHT_IZ,
            0.0,
            fuel=60.0,
            gear=True,
        ),
    ),  # fmt: skip
    actuators={
        "de": Actuator(tau=0.05, rate_limit=60 * DEG, lower=-28 * DEG, upper=23 * DEG),
        "da": Actuator(tau=0.05, rate_limit=60 * DEG, lower=-20 * DEG, upper=20 * DEG),
        "dr": Actuator(tau=0.05, rate_limit=60 * DEG, lower=-24 * DEG, upper=24 * DEG),
        "throttle": Actuator(tau=0.4, rate_limit=0.5, lower=0.0, upper=1.0),
    },
    sign_convention={
        "elevator": "te_down_positive",
        "aileron": "right_te_down_positive",
        "rudder": "te_left_positive",
    },
    predicted_errors={
        "CL0": 0.03,
        "CLa": -0.04,
        "CLq": 0.10,
        "CLadot": -0.10,
        "CLde": 0.06,
        "CD0": 0.06,
        "k": -0.05,
        "Cm0": 0.08,
        "Cma": 0.07,
        "Cmq": -0.08,
        "Cmadot": 0.12,
        "Cmde": 0.05,
        "CYb": 0.05,
        "CYp": -0.10,
        "CYr": 0.08,
        "CYdr": -0.06,
        "Clb": 0.08,
        "Clp": 0.05,
        "Clr": -0.10,
        "Clda": -0.05,
        "Cldr": 0.10,
        "Cnb": -0.07,
        "Cnp": 0.15,
        "Cnr": 0.10,
        "Cnda": -0.12,
        "Cndr": 0.06,
    },  # fmt: skip
    sources=(
        "Roskam, Airplane Flight Dynamics Part I, App. B, Airplane A (Cessna 182) cruise "
        "derivatives and geometry; polar CD0 0.027, k 1/(pi 0.8 AR); engine deck from a "
        "171.5 kW propeller model"
    ),
)

# Roskam, Airplane Flight Dynamics Part I, Appendix B, business jet (Learjet 24), cruise:
# 40000 ft, M 0.70, W 13000 lb.
JET_AERO = AeroModel(
    CL0=0.13, CLa=5.84, CLq=4.7, CLadot=2.2, CLde=0.46,
    CD0=0.0216, k=0.0708,
    Cm0=0.05, Cma=-0.64, Cmq=-15.5, Cmadot=-6.7, Cmde=-1.24,
    CY0=0.0, CYb=-0.73, CYp=0.0, CYr=0.40, CYda=0.0, CYdr=0.14,
    Cl0=0.0, Clb=-0.11, Clp=-0.45, Clr=0.16, Clda=-0.178, Cldr=0.019,
    Cn0=0.0, Cnb=0.127, Cnp=-0.008, Cnr=-0.20, Cnda=0.020, Cndr=-0.074,
)  # fmt: skip

_JET_IX, _JET_IY, _JET_IZ, _JET_IXZ = (28000 * SLUGFT2, 18800 * SLUGFT2, 47000 * SLUGFT2,
                                       1300 * SLUGFT2)  # fmt: skip
_JET_M = 13000 * LB
_JET_MACH = (0.0, 0.2, 0.4, 0.6, 0.8, 0.9)
_JET_ALT = (0.0, 3000.0, 6000.0, 9000.0, 12000.0)
_JET_CLEAN = Configuration("clean", _JET_M, 0.25, _JET_IX, _JET_IY, _JET_IZ, _JET_IXZ, fuel=1800.0)

JET = AircraftModel(
    name="ftdb-jet",
    type="light twin-turbojet business jet (Learjet 24-like)",
    registration="D-CFTJ",
    hq_class="II",
    s=230 * FT**2,
    b=34.0 * FT,
    cbar=7.04 * FT,
    cg_ref=0.25,
    aero=JET_AERO,
    thrust=ThrustModel(
        mach=_JET_MACH,
        altitude=_JET_ALT,
        throttle=_THR,
        thrust=_table(_JET_MACH, _JET_ALT, _THR, _jet_thrust),
        tilt=0.035,
        arm=-0.25,
        tsfc=2.8e-5,
        uncertainty=0.04,
    ),
    configurations=(
        _JET_CLEAN,
        replace(
            _JET_CLEAN,
            name="approach",
            flaps_deg=20.0,
            gear=True,
            aero_delta=(("CL0", 0.35), ("CD0", 0.045), ("Cm0", -0.06), ("k", 0.005)),
        ),
        replace(
            _JET_CLEAN,
            name="speed-brake",
            speed_brake=True,
            aero_delta=(("CD0", 0.030), ("Cm0", 0.01)),
        ),
        Configuration(
            "clean-light",
            5000.0,
            0.29,
            0.85 * _JET_IX,
            0.92 * _JET_IY,
            0.88 * _JET_IZ,
            0.9 * _JET_IXZ,
            fuel=900.0,
        ),
    ),  # fmt: skip
    actuators={
        "de": Actuator(tau=0.05, rate_limit=40 * DEG, lower=-20 * DEG, upper=15 * DEG),
        "da": Actuator(tau=0.05, rate_limit=40 * DEG, lower=-15 * DEG, upper=15 * DEG),
        "dr": Actuator(tau=0.05, rate_limit=40 * DEG, lower=-25 * DEG, upper=25 * DEG),
        "throttle": Actuator(tau=1.2, rate_limit=0.3, lower=0.0, upper=1.0),
    },
    sign_convention={
        "elevator": "te_up_positive",
        "aileron": "right_te_up_positive",
        "rudder": "te_left_positive",
    },
    predicted_errors={
        "CL0": -0.05,
        "CLa": 0.03,
        "CLq": -0.08,
        "CLadot": 0.10,
        "CLde": -0.05,
        "CD0": -0.04,
        "k": 0.06,
        "Cm0": -0.06,
        "Cma": -0.06,
        "Cmq": 0.07,
        "Cmadot": -0.10,
        "Cmde": -0.04,
        "CYb": -0.04,
        "CYr": -0.07,
        "CYdr": 0.08,
        "Clb": -0.07,
        "Clp": -0.04,
        "Clr": 0.09,
        "Clda": 0.05,
        "Cldr": -0.10,
        "Cnb": 0.06,
        "Cnp": -0.20,
        "Cnr": -0.08,
        "Cnda": 0.12,
        "Cndr": -0.05,
    },  # fmt: skip
    sources=(
        "Roskam, Airplane Flight Dynamics Part I, App. B, business jet (Learjet 24) cruise "
        "derivatives, geometry and inertias; polar CD0 0.0216, k from CD1 0.0335 at CL1 0.41; "
        "engine deck from a two-turbojet (CJ610-like) lapse model"
    ),
)

AIRCRAFT: dict[str, AircraftModel] = {LIGHT.name: LIGHT, JET.name: JET}


def get_aircraft(name: str) -> AircraftModel:
    """The demo aircraft called ``name`` ('ftdb-light' or 'ftdb-jet')."""
    try:
        return AIRCRAFT[name]
    except KeyError:
        raise KeyError(f"unknown aircraft {name!r}; have {sorted(AIRCRAFT)}") from None


def aero_truth(name: str, config: str = "clean", **condition: float) -> dict[str, float]:
    """The simulator's exact aerodynamic terms (AERO_TERMS, per rad) of an aircraft and
    configuration at a flight condition (axis name -> SI value: alpha, mach, ...). The demo
    models are linear with constant derivatives, so the condition does not change them; it
    is taken so that a check against truth reads the truth where each table node lies."""
    return get_aircraft(name).aero_for(config).as_dict()
