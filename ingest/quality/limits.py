"""Physical ranges (SI) of canonical channels, discrete channels, and plausible unit mix-ups.

Ranges are generous envelopes for fixed-wing and rotorcraft flight test; a profile may give
its own per channel (``range = [min, max]``).
"""

from __future__ import annotations

import math

__all__ = ["DISCRETE", "RANGES", "UNIT_MIXUPS", "WRAPPED"]

_G = 9.80665
RANGES: dict[str, tuple[float, float]] = {
    "alpha": (-1.0, 1.6),
    "beta": (-1.0, 1.0),
    "alpha_vane": (-1.0, 1.6),
    "beta_vane": (-1.0, 1.0),
    "p": (-7.0, 7.0),
    "q": (-4.0, 4.0),
    "r": (-4.0, 4.0),
    "pdot": (-40.0, 40.0),
    "qdot": (-20.0, 20.0),
    "rdot": (-20.0, 20.0),
    "ax": (-15 * _G, 15 * _G),
    "ay": (-15 * _G, 15 * _G),
    "az": (-15 * _G, 15 * _G),
    "nz": (-6.0, 12.0),
    "phi": (-math.pi - 1e-6, math.pi + 1e-6),
    "theta": (-math.pi / 2 - 1e-6, math.pi / 2 + 1e-6),
    "psi": (-2 * math.pi, 2 * math.pi),
    "vtas": (0.0, 1000.0),
    "vcas": (0.0, 800.0),
    "veas": (0.0, 800.0),
    "mach": (0.0, 3.0),
    "qbar": (0.0, 2.0e5),
    "h": (-1000.0, 30000.0),
    "h_gps": (-1000.0, 30000.0),
    "ps": (1000.0, 110000.0),
    "pt": (1000.0, 400000.0),
    "qc": (-2000.0, 300000.0),
    "tt": (180.0, 450.0),
    "sat": (170.0, 330.0),
    "rho": (0.01, 1.6),
    "vn": (-1000.0, 1000.0),
    "ve": (-1000.0, 1000.0),
    "vd": (-500.0, 500.0),
    "wind_n": (-150.0, 150.0),
    "wind_e": (-150.0, 150.0),
    "wind_d": (-50.0, 50.0),
    "de": (-1.0, 1.0),
    "da": (-1.0, 1.0),
    "dr": (-1.0, 1.0),
    "df": (-0.2, 1.6),
    "throttle": (-0.05, 1.05),
    "rpm": (0.0, 2.0e4),
    "thrust": (-1.0e5, 5.0e5),
    "fuel_mass": (0.0, 2.0e5),
    "mass": (0.0, 6.0e5),
    "gear": (0.0, 1.0),
    "speed_brake": (0.0, 1.0),
}

# Channels whose values legitimately stay constant for long (no frozen/saturation verdicts).
DISCRETE = frozenset({"gear", "speed_brake", "df", "throttle", "mass", "fuel_mass"})

# Angles that wrap (a 2 pi jump is no step): steps are taken modulo 2 pi.
WRAPPED = frozenset({"psi"})

# By stored SI unit: (what it probably was, factor, offset) with si_true = stored*factor+offset.
_D = math.pi / 180.0
UNIT_MIXUPS: dict[str, tuple[tuple[str, float, float], ...]] = {
    "rad": (("deg declared as rad", _D, 0.0), ("rad declared as deg", 1 / _D, 0.0)),
    "rad/s": (("deg/s declared as rad/s", _D, 0.0), ("rad/s declared as deg/s", 1 / _D, 0.0)),
    "rad/s^2": (("deg/s^2 declared as rad/s^2", _D, 0.0),),
    "Pa": (
        ("hPa declared as Pa", 100.0, 0.0),
        ("kPa declared as Pa", 1000.0, 0.0),
        ("psi declared as Pa", 6894.757293168361, 0.0),
        ("inHg declared as Pa", 3386.388640341, 0.0),
        ("Pa declared as hPa", 0.01, 0.0),
    ),
    "K": (("degC declared as K", 1.0, 273.15), ("K declared as degC", 1.0, -273.15)),
    "m/s": (("kt declared as m/s", 1852 / 3600, 0.0), ("m/s declared as kt", 3600 / 1852, 0.0)),
    "m/s^2": (("g declared as m/s^2", _G, 0.0), ("m/s^2 declared as g", 1 / _G, 0.0)),
    "m": (("m declared as ft", 1 / 0.3048, 0.0),),
}
