"""Checks of requests and definition files before any work: unknown vocabulary values and
names (with the closest allowed one), inverted ranges, row limits, unknown keys.

Every check raises :class:`ftdb.catalog.RequestError` with one line that says where the
problem is and how to fix it. The values of configurations are checked by
``ftdb.validation`` (ranges, units); this module checks that the keys are known.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from typing import Any

from ftdb.catalog import RequestError

# Configuration labels with a fixed vocabulary (the others are free text).
CONFIG_VALUES: dict[str, tuple[str, str]] = {
    "gear": ("up", "down"),
    "speed_brake": ("retracted", "extended"),
}

# Analysis runs: the kinds the jobs write (their statuses: ftdb.vocab.RUN_STATUSES).
RUN_KINDS = ("derivatives", "polar")

# The aircraft definition file (docs/aircraft.md): top-level keys, tables, their keys.
AIRCRAFT_KEYS = (
    "name",
    "type",
    "registration",
    "hq_class",
    "geometry",
    "sign_convention",
    "thrust",
    "configurations",
    "predicted",
    "limits",
    "sensor_positions",
)
AIRCRAFT_TABLES = ("geometry", "sign_convention", "thrust", "predicted", "limits",
                   "sensor_positions")  # fmt: skip
HQ_CLASSES = ("I", "II", "III", "IV")
GEOMETRY_KEYS = ("s", "b", "cbar")
CONFIGURATION_KEYS = ("name", "flaps_deg", "slats", "gear", "speed_brake", "stores",
                      "control_law", "mass", "cg_mac", "ix", "iy", "iz", "ixz", "fuel")  # fmt: skip


def closest(value: str, allowed: Iterable[str]) -> str | None:
    """The allowed value most like ``value`` (None when none is close)."""
    found = difflib.get_close_matches(str(value), [str(a) for a in allowed], n=1, cutoff=0.5)
    return found[0] if found else None


def unknown(what: str, value: Any, allowed: Iterable[str], *, limit: int = 30) -> str:
    """``unknown WHAT 'value' (did you mean 'x'?); known: a, b, ...`` (one line)."""
    allowed = [str(a) for a in allowed]
    near = closest(str(value), allowed)
    hint = f" (did you mean {near!r}?)" if near else ""
    shown = ", ".join(allowed[:limit]) + (", ..." if len(allowed) > limit else "")
    return f"unknown {what} {value!r}{hint}; known: {shown or 'none'}"


def check_choice(what: str, value: Any, allowed: Iterable[str]) -> None:
    """Raise RequestError when ``value`` is not one of ``allowed``."""
    allowed = list(allowed)
    if value not in allowed:
        raise RequestError(unknown(what, value, allowed))


def check_range(what: str, rng: tuple[float | None, float | None] | None) -> None:
    """Raise RequestError for an inverted (LO > HI) or non-finite range."""
    if rng is None:
        return
    lo, hi = rng
    for bound in (lo, hi):
        if bound is not None and not math.isfinite(bound):
            raise RequestError(f"{what} range: bound {bound} is not a finite number")
    if lo is not None and hi is not None and lo > hi:
        raise RequestError(
            f"{what} range {lo:g}:{hi:g} is inverted; write it LO:HI ({hi:g}:{lo:g})"
        )


def check_limit(limit: int | None, what: str = "limit") -> None:
    """A row limit is None (all rows) or a positive number."""
    if limit is not None and limit < 1:
        raise RequestError(f"{what} {limit}: must be at least 1 (leave it out for all rows)")


def check_keys(where: str, table: Mapping[str, Any], allowed: Iterable[str]) -> None:
    """Raise RequestError for the first key of ``table`` not in ``allowed``."""
    allowed = list(allowed)
    for key in table:
        if key not in allowed:
            raise RequestError(f"{where}: " + unknown("key", key, allowed))


def _configuration(where: str, cfg: Any) -> dict[str, Any]:
    """A ``[[configurations]]`` table with known keys and valid values (ftdb.validation),
    gear and speed brake as their words ('up'/'down', 'retracted'/'extended')."""
    from ftdb.validation import check_configuration

    if not isinstance(cfg, Mapping):
        raise RequestError(f"{where}: must be a table ([[configurations]])")
    name = cfg.get("name")
    if not isinstance(name, str) or not name.strip():
        raise RequestError(f"{where}: a configuration needs a name (a string)")
    where = f"{where} ({name})"
    check_keys(where, cfg, CONFIGURATION_KEYS)
    try:
        check_configuration(cfg)
    except ValueError as exc:
        raise RequestError(f"{where} {exc}") from None
    if "fuel" in cfg and (
        isinstance(cfg["fuel"], bool) or not isinstance(cfg["fuel"], int | float)
    ):
        raise RequestError(f"{where} fuel: must be a number in kg, got {cfg['fuel']!r}")
    out = dict(cfg)
    for key, (off, on) in CONFIG_VALUES.items():
        if isinstance(out.get(key), bool):
            out[key] = on if out[key] else off
    return out


def check_aircraft_definition(definition: Mapping[str, Any]) -> dict[str, Any]:
    """An aircraft definition (docs/aircraft.md) checked for unknown keys, tables where tables
    belong, a positive geometry and valid configurations; returns it with the configurations'
    gear and speed brake as words."""
    check_keys("aircraft definition", definition, AIRCRAFT_KEYS)
    name = definition.get("name")
    if not isinstance(name, str) or not name.strip():
        raise RequestError("aircraft definition lacks name (a string)")
    where = f"aircraft {name!r}"
    for key in ("type", "registration"):
        if key in definition and not isinstance(definition[key], str):
            raise RequestError(f"{where} {key} = {definition[key]!r}: must be a string")
    if "hq_class" in definition:
        check_choice(f"{where} hq_class", str(definition["hq_class"]), HQ_CLASSES)
    for key in AIRCRAFT_TABLES:
        if key in definition and not isinstance(definition[key], Mapping):
            raise RequestError(f"{where} {key}: must be a table ([{key}])")
    if "sign_convention" in definition:
        from ftdb.validation import check_sign_conventions

        try:
            check_sign_conventions(definition["sign_convention"])
        except ValueError as exc:
            raise RequestError(f"{where} {exc}") from None
    geom = definition.get("geometry", {})
    check_keys(f"{where} [geometry]", geom, GEOMETRY_KEYS)
    missing = [k for k in GEOMETRY_KEYS if k not in geom]
    if missing:
        raise RequestError(f"aircraft definition lacks geometry.{', geometry.'.join(missing)}")
    for key in GEOMETRY_KEYS:
        v = geom[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise RequestError(f"{where} [geometry] {key} = {v!r}: must be a positive number (SI)")
    cfgs = definition.get("configurations", [])
    if not isinstance(cfgs, list):
        raise RequestError(
            f"{where} configurations: must be an array of tables ([[configurations]])"
        )
    checked = [_configuration(f"{where} configurations[{i}]", c) for i, c in enumerate(cfgs)]
    names = [c["name"] for c in checked]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise RequestError(f"{where}: configuration {dup!r} is defined twice")
    return {**definition, "configurations": checked}
