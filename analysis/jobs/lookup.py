"""Catalog look-ups shared by the analysis jobs: the maneuvers a request names, and the
aircraft and configuration a maneuver was flown in.

A maneuver's configuration is the one segmentation (or a relabel) gave it. When it has none,
the aircraft's configuration is used only if the aircraft has exactly one; otherwise the
configuration stays unknown (``AircraftInfo.configuration`` None, its mass and inertias None)
and a job that needs them raises, naming the maneuver and why it has no configuration. A
maneuver is never silently analysed with the mass and inertias of another configuration.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ftdb.catalog import Catalog, CatalogError
from ftdb.query import CONDITION_KEYS, ManeuverFilter, parse_range, query_maneuvers

__all__ = [
    "CONFIGURATION_VALUES",
    "AircraftInfo",
    "maneuver_aircraft",
    "parse_maneuver_spec",
    "resolve_maneuvers",
]

CONFIGURATION_VALUES = ("mass", "ix", "iy", "iz", "ixz")

_IDS = re.compile(r"^\s*\d+(\s*-\s*\d+)?(\s*,\s*\d+(\s*-\s*\d+)?)*\s*$")


def parse_maneuver_spec(spec: str) -> list[int] | ManeuverFilter:
    """``"3,5,7-9"`` -> maneuver ids; otherwise space-separated ``key=value`` filter terms:
    ``type=roller_coaster,windup_turn``, ``aircraft=NAME``, ``flight=ID|SORTIE``,
    ``record=ID``, ``quality=LO:HI``, condition ranges (``mach=0.5:0.6``, ``altitude=LO:HI``,
    ...) and configuration keys as ``config.KEY=VALUE`` (e.g. ``config.name=clean``)."""
    if _IDS.match(spec):
        ids: list[int] = []
        for part in spec.split(","):
            lo, _, hi = part.strip().partition("-")
            ids.extend(range(int(lo), int(hi) + 1) if hi else [int(lo)])
        return ids
    kw: dict[str, Any] = {}
    conditions: dict[str, Any] = {}
    config: dict[str, str] = {}
    for term in spec.split():
        key, sep, value = term.partition("=")
        if not sep or not value:
            raise CatalogError(f"maneuver query term {term!r} must be KEY=VALUE")
        if key == "type":
            kw["type"] = value.split(",")
        elif key in ("aircraft", "flight", "source"):
            kw[key] = value
        elif key in ("record", "limit", "test_point"):
            kw[key] = int(value)
        elif key == "quality":
            kw["quality"] = parse_range(value)
        elif key in CONDITION_KEYS:
            conditions[key] = parse_range(value)
        elif key.startswith("config."):
            config[key.removeprefix("config.")] = value
        else:
            raise CatalogError(
                f"unknown maneuver query key {key!r}; use type, aircraft, flight, record, "
                f"quality, {', '.join(CONDITION_KEYS)} or config.KEY"
            )
    return ManeuverFilter(conditions=conditions or None, config=config or None, **kw)


def resolve_maneuvers(catalog: Catalog, spec: str | Sequence[int]) -> list[int]:
    """Maneuver ids from ids or a query string (see ``parse_maneuver_spec``)."""
    parsed = list(spec) if not isinstance(spec, str) else parse_maneuver_spec(spec)
    if isinstance(parsed, ManeuverFilter):
        ids = [int(i) for i in query_maneuvers(catalog, parsed, with_runs=False)["id"]]
        if not ids:
            raise CatalogError(f"no maneuvers match {spec!r}")
        return ids
    if not parsed:
        raise CatalogError("no maneuvers given")
    return [int(i) for i in parsed]


@dataclass(frozen=True)
class AircraftInfo:
    """A maneuver's aircraft (reference area ``s`` m^2, span ``b`` m, chord ``cbar`` m,
    thrust table, predicted aerodynamics, stored definition) and configuration (name, mass kg,
    inertias kg m^2; None where unknown). ``configuration_note`` says why the configuration
    is unknown, or that it is the aircraft's only one; empty when the maneuver names it.
    ``gravity`` [m/s^2] is the record's local gravity where its sidecar gives one (None: the
    model's); ``record_values`` names the values the record's sidecar set."""

    maneuver_id: int
    aircraft_id: int
    name: str
    hq_class: str
    s: float
    b: float
    cbar: float
    thrust: dict[str, Any] = field(default_factory=dict)
    predicted: dict[str, Any] = field(default_factory=dict)
    definition: dict[str, Any] = field(default_factory=dict)
    configuration: str | None = None
    mass: float | None = None
    ix: float | None = None
    iy: float | None = None
    iz: float | None = None
    ixz: float | None = None
    configuration_note: str = ""
    gravity: float | None = None
    record_values: tuple[str, ...] = ()

    def lacking(self, keys: Sequence[str]) -> list[str]:
        """The configuration values among ``keys`` (mass, ix, ...) that are unknown."""
        return [k for k in keys if getattr(self, k) is None]

    def describe(self) -> str:
        """``maneuver 3 (aircraft 'X', configuration 'clean')``, with the note if any."""
        cfg = "no configuration"
        if self.configuration is not None:
            cfg = f"configuration {self.configuration!r}"
        note = f"; {self.configuration_note}" if self.configuration_note else ""
        return f"maneuver {self.maneuver_id} (aircraft {self.name!r}, {cfg}{note})"


def maneuver_aircraft(
    catalog: Catalog,
    maneuver_id: int,
    aircraft_id: int | None,
    configuration_id: int | None,
    *,
    job: str = "analysis",
    record_id: int | None = None,
) -> AircraftInfo:
    """The aircraft and configuration of maneuver ``maneuver_id`` (its ``aircraft_id`` and
    ``configuration_id``, e.g. from ``ftdb.runs.maneuver_data(...).info``); ``job`` names
    the analysis in the error when the maneuver has no aircraft. A maneuver without a
    configuration gets the aircraft's configuration only when it has exactly one. With
    ``record_id`` the record's sidecar values (``Record.meta["values"]``: mass, inertias,
    gravity) take the place of the configuration's and are named in ``record_values``."""
    from ftdb.models import Aircraft, Configuration, Record

    if aircraft_id is None:
        raise CatalogError(f"maneuver {maneuver_id} has no aircraft; the {job} needs its geometry")
    with catalog.session() as s:
        ac = s.get(Aircraft, aircraft_id)
        if ac is None:
            raise CatalogError(f"maneuver {maneuver_id}: no aircraft {aircraft_id}")
        note = ""
        if configuration_id is not None:
            cfg = s.get(Configuration, configuration_id)
            if cfg is None:
                raise CatalogError(
                    f"maneuver {maneuver_id}: its configuration {configuration_id} is not in "
                    f"the catalog"
                )
        elif len(ac.configurations) == 1:
            cfg = ac.configurations[0]
            note = "the maneuver names none; the aircraft's only configuration"
        else:
            cfg = None
            names = ", ".join(repr(c.name) for c in ac.configurations) or "none"
            note = (
                f"the maneuver names none and the aircraft has {len(ac.configurations)} "
                f"({names}): set the maneuver's configuration"
            )
        values = {k: None if cfg is None else getattr(cfg, k) for k in CONFIGURATION_VALUES}
        rec = s.get(Record, record_id) if record_id is not None else None
        given = dict((rec.meta or {}).get("values") or {}) if rec is not None else {}
        from_record = tuple(k for k in CONFIGURATION_VALUES if given.get(k) is not None)
        values.update({k: given[k] for k in from_record})
        gravity = given.get("gravity")
        return AircraftInfo(
            maneuver_id=int(maneuver_id),
            aircraft_id=int(ac.id),
            name=ac.name,
            hq_class=ac.hq_class or "I",
            s=float(ac.s_ref),
            b=float(ac.b_ref),
            cbar=float(ac.c_ref),
            thrust=dict(ac.thrust or {}),
            predicted=dict(ac.predicted or {}),
            definition=dict(ac.definition or {}),
            configuration=None if cfg is None else cfg.name,
            configuration_note=note,
            gravity=None if gravity is None else float(gravity),
            record_values=from_record + (("gravity",) if gravity is not None else ()),
            **{k: None if v is None else float(v) for k, v in values.items()},
        )
