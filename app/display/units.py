"""Display units: SI values shown in a unit system, rounded for tables, exact (without float
noise) for CSV and JSON, with a unit label on every column.

Systems (``ftdb.settings.UNIT_SYSTEMS``; ``--units``, ``FTDB_UNITS`` or ``units = "..."`` in
ftdb.toml):

- ``si``: m, m/s, rad, rad/s, Pa, kg, N, K, kg m^2 (what the catalog stores);
- ``ft-kt-deg``: altitude and lengths in ft, airspeeds in kt, angles in deg, angular rates in
  deg/s, temperatures in degC; everything else SI;
- ``us``: as ft-kt-deg, and pressures in psf (lbf/ft^2), masses in lb, forces in lbf, inertias
  in slug ft^2, areas in ft^2, accelerations in ft/s^2, temperatures in degF.

The factors are the exact definitions (1 ft = 0.3048 m, 1 kt = 1852/3600 m/s, 1 lb =
0.45359237 kg, 1 lbf = 4.4482216152605 N); tests/test_cli_units.py checks each against pint
(imported there, not here: pint takes ~0.3 s to load). Derivatives and other coefficients
stay per radian in every system, as estimated; flap angles stay in degrees, as defined.

A table cell keeps the resolution the field has in SI (altitude to 1 m shows to 1 ft, an angle
to 1e-4 rad to 0.01 deg); a number without a known field shows 4 significant digits. CSV and
JSON keep full precision, less the noise of binary floats (``exact``: the shortest repr after
rounding to 12 significant digits, 13.92 rather than 13.920000000000002).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ftdb.settings import UNIT_SYSTEMS

EXACT_DIGITS = 12
TABLE_DIGITS = 4


@dataclass(frozen=True)
class Field:
    """How a column is shown: the SI unit of its stored value ('' for a pure number), the
    decimals of a table cell in that unit (None: ``TABLE_DIGITS`` significant digits), and the
    name to show when the stored name carries the unit (``s_ref_m2`` -> ``s_ref``)."""

    si: str
    decimals: int | None = None
    name: str | None = None
    converted: bool = True  # False: shown in its SI unit in every system (mode frequencies)


# SI unit -> system -> (shown unit, factor, offset, pint spelling): shown = SI * factor + offset
_FT, _KT, _DEG = 1 / 0.3048, 3600 / 1852, 180 / math.pi
_LB, _LBF = 1 / 0.45359237, 1 / 4.4482216152605
CONVERSIONS: dict[str, dict[str, tuple[str, float, float, str]]] = {
    "m": {"ft-kt-deg": ("ft", _FT, 0.0, "ft"), "us": ("ft", _FT, 0.0, "ft")},
    "m/s": {"ft-kt-deg": ("kt", _KT, 0.0, "knot"), "us": ("kt", _KT, 0.0, "knot")},
    "rad": {"ft-kt-deg": ("deg", _DEG, 0.0, "deg"), "us": ("deg", _DEG, 0.0, "deg")},
    "rad/s": {"ft-kt-deg": ("deg/s", _DEG, 0.0, "deg/s"), "us": ("deg/s", _DEG, 0.0, "deg/s")},
    "K": {"ft-kt-deg": ("degC", 1.0, -273.15, "degC"), "us": ("degF", 1.8, -459.67, "degF")},
    "Pa": {"us": ("psf", _LBF / _FT**2, 0.0, "lbf/ft**2")},
    "kg": {"us": ("lb", _LB, 0.0, "lb")},
    "N": {"us": ("lbf", _LBF, 0.0, "lbf")},
    "kg m^2": {"us": ("slug ft^2", _LBF * _FT, 0.0, "slug*ft**2")},
    "m^2": {"us": ("ft^2", _FT**2, 0.0, "ft**2")},
    "m/s^2": {"us": ("ft/s^2", _FT, 0.0, "ft/s**2")},
}

_AIRSPEED = Field("m/s", 1)
_ANGLE = Field("rad", 4)
_RATE = Field("rad/s", 4)
_TIME = Field("s", 2)
_INERTIA = Field("kg m^2", 0)
FIELDS: dict[str, Field] = {
    "altitude": Field("m", 0),
    "vcas": _AIRSPEED, "vtas": _AIRSPEED, "veas": _AIRSPEED,
    "qbar": Field("Pa", 0),
    "mach": Field("", 3),
    "alpha_trim": _ANGLE, "alpha": _ANGLE, "beta": _ANGLE, "theta": _ANGLE, "phi": _ANGLE,
    "p": _RATE, "q": _RATE, "r": _RATE,
    "load_factor": Field("", 3),
    "mass": Field("kg", 0), "mass_kg": Field("kg", 0, "mass"),
    "cg_mac": Field("", 3),
    "quality": Field("", 2), "best_quality": Field("", 2),
    "t_start": _TIME, "t_end": _TIME, "duration_s": Field("s", 2, "duration"),
    "s_ref_m2": Field("m^2", 3, "s_ref"), "b_ref_m": Field("m", 3, "b_ref"),
    "c_ref_m": Field("m", 3, "c_ref"),
    "ix": _INERTIA, "iy": _INERTIA, "iz": _INERTIA, "ixz": _INERTIA,
    "flaps_deg": Field("deg", 0, "flaps"),
    "thrust": Field("N", 0),
    "oat": Field("K", 1), "tat": Field("K", 1),
    "omega_n": Field("rad/s", None, converted=False),
    "period": Field("s"), "time_constant": Field("s"), "time_to_half": Field("s"),
    "time_to_double": Field("s"),
}  # fmt: skip


def exact(value: Any) -> Any:
    """A float without binary noise: the shortest repr after rounding to 12 significant
    digits (13.92 for 13.920000000000002); other values (and inf, nan) unchanged."""
    if isinstance(value, float) or type(value).__name__.startswith("float"):
        v = float(value)
        return float(f"{v:.{EXACT_DIGITS}g}") if math.isfinite(v) else v
    return value


def exact_data(data: Any) -> Any:
    """``exact`` applied to every float inside dicts, lists and tuples."""
    if isinstance(data, dict):
        return {k: exact_data(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [exact_data(v) for v in data]
    return exact(data)


def significant(value: float, digits: int = TABLE_DIGITS) -> str:
    """``value`` to ``digits`` significant digits, in fixed notation between 1e-4 and 1e9,
    without trailing zeros (0.05, 0.05092, 12346)."""
    if value == 0 or not math.isfinite(value):
        return "0" if value == 0 else str(value)
    mag = math.floor(math.log10(abs(value)))
    if mag < -4 or mag >= 9:
        return f"{value:.{digits - 1}e}"
    text = _fixed(value, max(0, digits - 1 - mag))
    return text.rstrip("0").rstrip(".") if "." in text else text


def _fixed(value: float, decimals: int) -> str:
    text = f"{value:.{decimals}f}"
    return text.lstrip("-") if text.lstrip("-").strip("0.") == "" else text  # no "-0.00"


def configuration_label(cfg: Mapping[str, Any] | str | None, row: Mapping[str, Any] = {}) -> str:
    """A configuration as people read it: ``landing (flaps 30°, gear down)``. ``cfg`` is a
    mapping (name, flaps_deg or flaps, gear, speed_brake, stores, control_law) or a name whose
    details come from ``row`` (a maneuver row's flaps_deg and gear)."""
    src = dict(row)
    if isinstance(cfg, Mapping):
        src.update(cfg)
        name = cfg.get("name")
    else:
        name = cfg
    parts = []
    flaps = src.get("flaps_deg", src.get("flaps"))
    if isinstance(flaps, int | float) and not (isinstance(flaps, float) and math.isnan(flaps)):
        parts.append(f"flaps {flaps:g}°")
    for key, label, plain in (("gear", "gear", ()), ("speed_brake", "speed brake", ("retracted",)),
                              ("stores", "stores", ("none",)),
                              ("control_law", "control law", ("direct",))):  # fmt: skip
        v = src.get(key)
        if isinstance(v, str) and v and v not in plain:
            parts.append(f"{label} {v}")
    rest = {k: v for k, v in (cfg.items() if isinstance(cfg, Mapping) else ())
            if k not in ("name", "flaps", "flaps_deg", "gear", "speed_brake", "stores",
                         "control_law")}  # fmt: skip
    parts += [f"{k} {v}" for k, v in rest.items()]
    head = str(name) if name else ""
    if not parts:
        return head
    return f"{head} ({', '.join(parts)})" if head else ", ".join(parts)


class Display:
    """SI values of named fields shown in one unit system (``system`` of UNIT_SYSTEMS)."""

    def __init__(self, system: str = "si") -> None:
        if system not in UNIT_SYSTEMS:
            raise ValueError(
                f"unknown unit system {system!r}: use one of {', '.join(UNIT_SYSTEMS)}"
            )
        self.system = system

    def unit(self, si: str) -> tuple[str, float, float]:
        """(shown unit, factor, offset) of an SI unit in this system."""
        conv = CONVERSIONS.get(si, {}).get(self.system)
        return (conv[0], conv[1], conv[2]) if conv else (si, 1.0, 0.0)

    def _unit_of(self, f: Field) -> tuple[str, float, float]:
        return self.unit(f.si) if f.converted else (f.si, 1.0, 0.0)

    def header(self, column: str) -> str:
        """The column's header with its unit: ``altitude [ft]``; a pure number or an unknown
        field keeps its name."""
        f = FIELDS.get(column)
        if f is None:
            return column
        name = f.name or column
        return f"{name} [{self._unit_of(f)[0]}]" if f.si else name

    def value(self, column: str, value: Any) -> Any:
        """The value converted (a number of a known field), else unchanged."""
        f = FIELDS.get(column)
        if f is None or not _is_number(value):
            return value
        _, factor, offset = self._unit_of(f)
        return value if (factor, offset) == (1.0, 0.0) else float(value) * factor + offset

    def exact(self, column: str, value: Any) -> Any:
        """The converted value at full precision without float noise (CSV, JSON)."""
        return exact(self.value(column, value))

    def cell(self, column: str, value: Any, row: Mapping[str, Any] | None = None) -> str:
        """Table text of one value: converted and rounded; configurations readable."""
        if column == "configuration":
            return configuration_label(value, row or {}) if value is not None else ""
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return ""
        if isinstance(value, dict) and "name" in value:
            return configuration_label(value)
        if isinstance(value, list | tuple):
            return ", ".join(self.cell("", v) for v in value)
        f = FIELDS.get(column)
        if not _is_number(value) or (
            isinstance(value, int) and (f is None or self._unit_of(f)[1:] == (1.0, 0.0))
        ):
            return str(value)
        v = float(self.value(column, value))
        if f is None or f.decimals is None:
            return significant(v)
        factor = self._unit_of(f)[1]
        return _fixed(v, max(0, round(f.decimals - math.log10(factor))))

    def record(self, row: Mapping[str, Any]) -> dict[str, Any]:
        """A JSON object in this system: converted fields renamed with their unit
        (``altitude_ft``, ``vcas_kt``); SI fields and others as they are."""
        out: dict[str, Any] = {}
        for k, v in row.items():
            f = FIELDS.get(k)
            unit, factor, offset = self._unit_of(f) if f else ("", 1.0, 0.0)
            if f is not None and (factor, offset) != (1.0, 0.0):
                out[f"{f.name or k}_{_key(unit)}"] = self.exact(k, v)
            elif isinstance(v, dict):
                out[k] = self.record(v)
            elif isinstance(v, list):
                out[k] = [self.record(x) if isinstance(x, dict) else exact_data(x) for x in v]
            else:
                out[k] = exact_data(v)
        return out

    def csv_columns(self, columns: Iterable[str]) -> list[str]:
        """CSV headers: every column with its unit label (``altitude [m]`` in SI too)."""
        return [self.header(c) for c in columns]


def _key(unit: str) -> str:
    return unit.replace("/", "_per_").replace("^", "").replace(" ", "_")


def _is_number(value: Any) -> bool:
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        or (
            type(value).__module__ == "numpy"
            and hasattr(value, "dtype")
            and value.dtype.kind in "iuf"
        )
    )


_STATE: dict[str, Any] = {"display": None, "explicit": False}


def use(system: str, *, explicit: bool = False) -> Display:
    """Make ``system`` the display of this process; ``explicit`` when the user asked for it
    on the command line (then JSON follows it too)."""
    _STATE["display"], _STATE["explicit"] = Display(system), explicit
    return _STATE["display"]


def current() -> Display:
    """The display in force: the one ``use`` set, else the settings' ``units`` (ftdb.toml,
    FTDB_UNITS), else SI."""
    if _STATE["display"] is None:
        from ftdb.settings import load_settings

        _STATE["display"] = Display(load_settings().units)
    return _STATE["display"]


def json_display() -> Display | None:
    """The display JSON output follows: the explicit ``--units`` when not SI, else None
    (JSON is SI with the keys of the Python API)."""
    d = _STATE["display"]
    return d if _STATE["explicit"] and d is not None and d.system != "si" else None


def reset() -> None:
    """Forget the display of this process (in-process callers, tests)."""
    _STATE["display"], _STATE["explicit"] = None, False
