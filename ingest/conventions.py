"""Control sign conventions applied at ingest.

A file's control positions are recorded in a sign convention per surface (vocabulary:
``ftdb.vocab.SIGN_CONVENTIONS``): the profile's ``[sign_convention]`` for that surface, else
the aircraft's ``[sign_convention]``, else the canonical one. The canonical channels ``de``,
``da``, ``dr`` are multiplied by the convention's factor (+1 or -1) after the unit
conversion; what was applied is kept on the record (``meta["sign_convention"]``).

A profile that also flips the channel (``sign = -1``) while the convention is not the
canonical one would convert twice: that is refused.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ftdb.vocab import CONTROL_SURFACES, sign_convention
from ingest.profiles import MappingPlan, Profile

__all__ = ["aircraft_sign_convention", "apply_sign_conventions"]


def aircraft_sign_convention(catalog: Any, ref: str | int | None) -> Mapping[str, str]:
    """The ``[sign_convention]`` of aircraft ``ref`` in the catalog ({} when there is no
    such aircraft: the record's transaction reports that)."""
    if ref is None:
        return {}
    from ftdb.catalog import CatalogError

    try:
        with catalog.session() as s:
            return dict(catalog.aircraft(s, ref).sign_convention or {})
    except CatalogError:
        return {}


def apply_sign_conventions(
    plan: MappingPlan, profile: Profile | None, aircraft: Mapping[str, str]
) -> tuple[MappingPlan, dict[str, dict[str, Any]]]:
    """``plan`` with the control channels turned to the canonical sign, and what was done:
    ``{"de": {"surface", "convention", "from", "factor"}, ...}`` for each mapped control.

    ValueError (one line naming the key) for an unknown convention or a double conversion.
    """
    own = dict(profile.sign_convention) if profile is not None else {}
    by_target = {c.target: c for c in plan.mapped}
    applied: dict[str, dict[str, Any]] = {}
    flip: set[str] = set()
    for surface, channel in CONTROL_SURFACES.items():
        cp = by_target.get(channel)
        if cp is None:
            continue
        if surface in own:
            origin, value = "profile", own[surface]
        elif surface in aircraft:
            origin, value = "aircraft", aircraft[surface]
        else:
            continue
        try:
            name, factor = sign_convention(surface, value)
        except ValueError as exc:
            raise ValueError(f"{origin} [sign_convention] {exc}") from None
        cmap = profile.channels.get(cp.source) if profile is not None else None
        if factor < 0 and cmap is not None and cmap.sign < 0:
            raise ValueError(
                f"channel {cp.source!r}: profile sign = -1 and the {origin}'s sign_convention "
                f"{surface} = {value!r} both convert {channel}; keep one (drop the sign)"
            )
        applied[channel] = {"surface": surface, "convention": name, "from": origin}
        applied[channel]["factor"] = factor
        if factor < 0:
            flip.add(channel)
    if not flip:
        return plan, applied
    chans = tuple(
        replace(c, scale=-c.scale, offset=-c.offset)
        if c.status != "unmapped" and c.target in flip
        else c
        for c in plan.channels
    )
    return replace(plan, channels=chans), applied
