"""Sharing rules of a joint compatibility fit: which sensor parameters one value covers.

Sensor parameters belong to sensor groups (``SENSOR_GROUPS``); a group's scope says over
which maneuvers its parameters take one value: ``campaign`` (every maneuver of the fit of
the same campaign; records without a campaign count as one), ``flight``, ``record`` or
``maneuver`` (one value per maneuver, as a single-maneuver fit). The wind (``wind``) is
``maneuver`` (one constant wind per maneuver, the default), ``record`` or ``flight``.
Initial states are always per maneuver. Written in the channel profile as
``[compatibility.sharing]``, e.g. ``vanes = "flight"``, ``accelerometers = "record"``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "SCOPES",
    "SENSOR_GROUPS",
    "WIND_SCOPES",
    "ManeuverKey",
    "Sharing",
    "group_of",
    "parse_sharing",
]

SENSOR_GROUPS: dict[str, tuple[str, ...]] = {
    "vanes": ("alpha_bias", "alpha_scale", "beta_bias", "beta_scale"),
    "airspeed": ("vtas_bias", "vtas_scale"),
    "accelerometers": tuple(f"{c}_{k}" for c in ("ax", "ay", "az") for k in ("bias", "scale")),
    "gyros": tuple(f"{c}_{k}" for c in ("p", "q", "r") for k in ("bias", "scale")),
    "attitude": ("phi_bias", "theta_bias", "psi_bias"),
    "altitude": ("h_bias",),
}
SCOPES: tuple[str, ...] = ("campaign", "flight", "record", "maneuver")
WIND_SCOPES: tuple[str, ...] = ("maneuver", "record", "flight")
WIND: tuple[str, ...] = ("wind_n", "wind_e", "wind_d")


def group_of(name: str) -> str | None:
    """The sensor group of a sensor parameter (``None`` for states and wind)."""
    for group, names in SENSOR_GROUPS.items():
        if name in names:
            return group
    return None


@dataclass(frozen=True)
class ManeuverKey:
    """Where a maneuver sits: its id (``None`` for a plain array fit), record, flight and
    campaign ids, and a label for messages."""

    maneuver_id: int | None
    record_id: int | None = None
    flight_id: int | None = None
    campaign_id: int | None = None
    label: str = ""

    def scope_key(self, scope: str, index: int) -> str:
        """The key of the value a parameter of ``scope`` takes here (``index``: position of the
        maneuver in the fit, for maneuvers without an id)."""
        if scope == "campaign":
            return "campaign" if self.campaign_id is None else f"campaign {self.campaign_id}"
        if scope == "flight":
            return f"flight {self.flight_id}" if self.flight_id is not None else "flight"
        if scope == "record":
            return f"record {self.record_id}" if self.record_id is not None else "record"
        mid = self.maneuver_id if self.maneuver_id is not None else f"#{index}"
        return f"maneuver {mid}"


@dataclass(frozen=True)
class Sharing:
    """Scope per sensor group (groups not named: ``default``) and of the wind."""

    groups: Mapping[str, str] = field(default_factory=dict)
    default: str = "campaign"
    wind: str = "maneuver"

    def __post_init__(self) -> None:
        for group, scope in self.groups.items():
            if group not in SENSOR_GROUPS:
                raise ValueError(
                    f"sharing: unknown sensor group {group!r}; known: {', '.join(SENSOR_GROUPS)}"
                )
            if scope not in SCOPES:
                raise ValueError(
                    f"sharing: {group} = {scope!r}: expected one of {', '.join(SCOPES)}"
                )
        if self.default not in SCOPES:
            raise ValueError(f"sharing: default = {self.default!r}: expected one of {SCOPES}")
        if self.wind not in WIND_SCOPES:
            raise ValueError(
                f"sharing: wind = {self.wind!r}: expected one of {', '.join(WIND_SCOPES)}"
            )

    def scope(self, name: str) -> str:
        """The scope of parameter ``name`` (sensor parameter or wind component)."""
        if name in WIND:
            return self.wind
        group = group_of(name)
        if group is None:
            return "maneuver"
        return self.groups.get(group, self.default)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (stored with the joint check)."""
        return {
            "default": self.default,
            "wind": self.wind,
            **{g: self.groups.get(g, self.default) for g in SENSOR_GROUPS},
        }


def parse_sharing(table: Mapping[str, Any] | None, **overrides: str) -> Sharing:
    """Sharing rules from a profile's ``[compatibility.sharing]`` table (``default``, ``wind``
    and sensor-group names as keys) with ``overrides`` (same keys) on top; a bad key or scope
    raises ``ValueError`` naming it."""
    items = {**dict(table or {}), **{k: v for k, v in overrides.items() if v is not None}}
    default = str(items.pop("default", "campaign"))
    wind = str(items.pop("wind", "maneuver"))
    return Sharing({str(k): str(v) for k, v in items.items()}, default=default, wind=wind)
