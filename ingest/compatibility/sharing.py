"""Sharing rules of a joint compatibility fit: which sensor parameters one value covers.

Sensor parameters belong to sensor groups (``SENSOR_GROUPS``); a group's scope says over
which maneuvers its parameters take one value: ``campaign`` (every maneuver of the fit of
the same campaign; records without a campaign count as one), ``flight``, ``record`` or
``maneuver`` (one value per maneuver, as a single-maneuver fit), or ``fixed`` (not estimated:
held at ``config.values`` or nominal). The horizontal wind (``wind``: ``wind_n wind_e``) and
the vertical wind (``wind_d``) take ``maneuver``, ``record``, ``flight`` or ``fixed``.
Initial states are always per maneuver. Written in the channel profile as
``[compatibility.sharing]``, e.g. ``vanes = "flight"``, ``accelerometers = "record"``.

The defaults are data (``DEFAULT_RULES``), after standard practice (Jategaonkar 2015,
ch. 10; Klein & Morelli 2006, ch. 10): the vertical wind is not estimated (it is the alpha
bias plus the pitch-attitude bias in another form, ``alpha = theta - gamma``), the horizontal
wind is one constant per maneuver, the attitude biases are estimated (the maneuvers together
tell them from the accelerometer and vane biases, which a single maneuver cannot) and every
sensor group is shared over the campaign.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from .config import CompatibilityConfig
from .errors import CompatibilityError

__all__ = [
    "DEFAULT_RULES",
    "SCOPES",
    "SENSOR_GROUPS",
    "WIND_SCOPES",
    "ManeuverKey",
    "Sharing",
    "group_of",
    "joint_config",
    "parse_sharing",
]

SENSOR_GROUPS: dict[str, tuple[str, ...]] = {
    "vanes": ("alpha_bias", "alpha_scale", "beta_bias", "beta_scale"),
    "airspeed": ("vtas_bias", "vtas_scale"),
    "pitot": ("qc_bias", "qc_scale"),
    "accelerometers": tuple(f"{c}_{k}" for c in ("ax", "ay", "az") for k in ("bias", "scale")),
    "gyros": tuple(f"{c}_{k}" for c in ("p", "q", "r") for k in ("bias", "scale")),
    "attitude": ("phi_bias", "theta_bias", "psi_bias"),
    "altitude": ("h_bias",),
}
SCOPES: tuple[str, ...] = ("campaign", "flight", "record", "maneuver", "fixed")
WIND_SCOPES: tuple[str, ...] = ("maneuver", "record", "flight", "fixed")
WIND: tuple[str, ...] = ("wind_n", "wind_e", "wind_d")
# The rules a fit uses where neither the profile nor the request says otherwise.
DEFAULT_RULES: dict[str, str] = {"default": "campaign", "wind": "maneuver", "wind_d": "fixed"}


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
    """Scope per sensor group (groups not named: ``default``), of the horizontal wind
    (``wind``) and of the vertical wind (``wind_d``)."""

    groups: Mapping[str, str] = field(default_factory=dict)
    default: str = DEFAULT_RULES["default"]
    wind: str = DEFAULT_RULES["wind"]
    wind_d: str = DEFAULT_RULES["wind_d"]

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
        for key, scope in (("wind", self.wind), ("wind_d", self.wind_d)):
            if scope not in WIND_SCOPES:
                raise ValueError(
                    f"sharing: {key} = {scope!r}: expected one of {', '.join(WIND_SCOPES)}"
                )

    def scope(self, name: str) -> str:
        """The scope of parameter ``name`` (sensor parameter or wind component)."""
        if name == "wind_d":
            return self.wind_d
        if name in WIND:
            return self.wind
        group = group_of(name)
        if group is None:
            return "maneuver"
        return self.groups.get(group, self.default)

    def held(self) -> tuple[str, ...]:
        """Sensor parameters and wind components whose scope is ``fixed`` (not estimated)."""
        names = [n for g, ns in SENSOR_GROUPS.items() for n in ns
                 if self.groups.get(g, self.default) == "fixed"]  # fmt: skip
        return (*names, *(w for w in WIND if self.scope(w) == "fixed"))

    def to_dict(self) -> dict[str, Any]:
        """JSON form (stored with the joint check)."""
        return {
            "default": self.default,
            "wind": self.wind,
            "wind_d": self.wind_d,
            **{g: self.groups.get(g, self.default) for g in SENSOR_GROUPS},
        }


def parse_sharing(table: Mapping[str, Any] | None, **overrides: str) -> Sharing:
    """Sharing rules from a profile's ``[compatibility.sharing]`` table (``default``, ``wind``,
    ``wind_d`` and sensor-group names as keys) with ``overrides`` (same keys) on top, over
    ``DEFAULT_RULES``; a bad key or scope raises ``ValueError`` naming it."""
    items = {**dict(table or {}), **{k: v for k, v in overrides.items() if v is not None}}
    top = {k: str(items.pop(k, v)) for k, v in DEFAULT_RULES.items()}
    return Sharing({str(k): str(v) for k, v in items.items()}, **top)


def joint_config(config: CompatibilityConfig, sharing: Sharing) -> CompatibilityConfig:
    """``config`` as the sharing rules make it: names of ``fixed`` scope held (at
    ``config.values`` or nominal; the vertical wind by default), and with the default free set
    the attitude biases estimated unless ``attitude`` is ``fixed``. An explicit ``free`` naming
    a parameter of ``fixed`` scope is refused."""
    held = sharing.held()
    if config.free is not None:
        clash = tuple(n for n in config.free if n in held)
        if clash:
            raise CompatibilityError(
                f"free parameters whose sharing scope is 'fixed': give them a scope "
                f"(e.g. --share {'wind_d' if 'wind_d' in clash else group_of(clash[0])}=flight)"
                " or leave them out of free",
                parameters=clash,
            )
    extra = tuple(n for n in held if n not in config.fixed)
    attitude = config.attitude_biases or (
        config.free is None and sharing.scope("theta_bias") != "fixed"
    )
    if not extra and attitude == config.attitude_biases:
        return config
    return replace(config, fixed=(*config.fixed, *extra), attitude_biases=attitude)
