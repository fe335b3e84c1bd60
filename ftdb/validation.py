"""Checks of the values engineers type: aircraft configurations, mass properties, sign
conventions and the per-record values of a sidecar. Numbers are SI (kg, kg m^2, m/s^2),
except ``flaps_deg`` (a setting label in degrees) and ``cg_mac`` (a fraction of the MAC).

Every check raises :class:`ValueError` with one line ``key: what is wrong (what is allowed)``;
callers prefix the file name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ftdb.vocab import sign_convention

__all__ = [
    "CONFIG_NUMBERS",
    "RECORD_VALUES",
    "check_configuration",
    "check_number",
    "check_record_values",
    "check_sign_conventions",
]

# key: (unit, lowest, highest); a bound of None is open; > 0 where the lowest is 0.0 exclusive
CONFIG_NUMBERS: dict[str, tuple[str, float | None, float | None]] = {
    "flaps_deg": ("deg", -90.0, 90.0),
    "mass": ("kg", 0.0, 1.0e6),
    "cg_mac": ("fraction of the MAC", -1.0, 2.0),
    "ix": ("kg m^2", 0.0, 1.0e9),
    "iy": ("kg m^2", 0.0, 1.0e9),
    "iz": ("kg m^2", 0.0, 1.0e9),
    "ixz": ("kg m^2", -1.0e9, 1.0e9),
}
_POSITIVE = {"mass", "ix", "iy", "iz", "gravity"}
# two-state fields: a boolean or one of the two words
STATE_WORDS = {"gear": ("up", "down"), "speed_brake": ("retracted", "extended")}
_TEXT = ("slats", "stores", "control_law")

# values a sidecar may give for its record (beside a configuration): numbers as above, plus
RECORD_VALUES: dict[str, tuple[str, float | None, float | None]] = {
    **{k: v for k, v in CONFIG_NUMBERS.items() if k != "flaps_deg"},
    "gravity": ("m/s^2", 9.7, 9.9),
}
RECORD_FLAGS = ("calm_air",)


def check_number(key: str, value: Any, unit: str, lo: float | None, hi: float | None) -> float:
    """``value`` as a float within [lo, hi] (``> 0`` for masses and inertias)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{key}: must be a number in {unit}, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{key}: must be finite, got {value!r}")
    low_ok = lo is None or (x > lo if key in _POSITIVE and lo == 0.0 else x >= lo)
    if not low_ok or (hi is not None and x > hi):
        low = f"> {lo:g}" if key in _POSITIVE and lo == 0.0 else f">= {lo:g}"
        raise ValueError(f"{key}: {x:g} {unit} is out of range ({low} and <= {hi:g})")
    return x


def check_configuration(cfg: Mapping[str, Any]) -> None:
    """A configuration table: name text, numbers in range, two-state and text fields."""
    name = cfg.get("name")
    if name is not None and not isinstance(name, str):
        raise ValueError(f"name: must be text, got {name!r}")
    for key, (unit, lo, hi) in CONFIG_NUMBERS.items():
        if key in cfg and cfg[key] is not None:
            check_number(key, cfg[key], unit, lo, hi)
    for key, words in STATE_WORDS.items():
        v = cfg.get(key)
        if v is not None and not isinstance(v, bool) and v not in words:
            raise ValueError(f"{key}: must be true/false or {' or '.join(map(repr, words))}")
    for key in _TEXT:
        v = cfg.get(key)
        if v is not None and not isinstance(v, str):
            raise ValueError(f"{key}: must be text, got {v!r}")


def check_record_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """The per-record values among ``values`` (mass properties, gravity, calm_air), checked."""
    out: dict[str, Any] = {}
    for key, (unit, lo, hi) in RECORD_VALUES.items():
        if key in values:
            out[key] = check_number(key, values[key], unit, lo, hi)
    for key in RECORD_FLAGS:
        if key in values:
            if not isinstance(values[key], bool):
                raise ValueError(f"{key}: must be true or false, got {values[key]!r}")
            out[key] = values[key]
    return out


def check_sign_conventions(conv: Any) -> dict[str, str]:
    """A ``[sign_convention]`` table: ``{surface: full convention name}`` (aliases resolved)."""
    if not isinstance(conv, Mapping):
        raise ValueError("sign_convention: must be a table of surface = convention")
    out: dict[str, str] = {}
    for surface, value in conv.items():
        try:
            out[surface] = sign_convention(surface, value)[0]
        except ValueError as exc:
            sep = "." if str(exc).startswith(f"{surface} =") else ": "
            raise ValueError(f"sign_convention{sep}{exc}") from None
    return out
