"""`ftdb records set`: move a record to another aircraft, flight or configuration and
re-derive its maneuvers' configuration, mass and CG with segmentation's rules.

The catalog change and its audit are ``ftdb.lifecycle.set_record``; this module supplies the
re-derivation (it reads the record's discrete channels): for each maneuver the configuration
is matched (``ingest.segmentation.configuration.match_configuration``) on flaps, gear and
speed brake measured over the ``TRIM_WINDOW`` s before the maneuver's start, the record's
configuration preferred; mass and CG follow from it (``flight_condition``: the fuel channel
when there is one). The measured condition (altitude, Mach, airspeeds, alpha, load factor)
depends on the data alone and is kept.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ftdb.catalog import Catalog
from ftdb.lifecycle import set_record as _set_record
from ingest.segmentation.condition import flight_condition
from ingest.segmentation.configuration import match_configuration, measured_configuration
from ingest.segmentation.segment import TRIM_WINDOW
from ingest.segmentation.step import aircraft_configurations, read_record

__all__ = ["set_record"]

CHANNELS = ("df", "gear", "speed_brake", "fuel_mass")


def _derive(catalog: Catalog) -> Any:
    """The re-derivation callback of ``ftdb.lifecycle.set_record`` for this catalog."""
    from sqlalchemy import select

    from ftdb.models import Channel

    def derive(s: Any, rec: Any, ac: Any, cfg: Any, mans: list[Any]) -> dict[int, dict[str, Any]]:
        have = set(s.scalars(select(Channel.name).where(Channel.record_id == rec.id)))
        names = [c for c in CHANNELS if c in have]
        t, ch = read_record(catalog, rec.id, names) if names else (np.empty(0), {})
        candidates = aircraft_configurations(s, ac.id)
        preferred = [cfg.name] if cfg is not None else []
        out: dict[int, dict[str, Any]] = {}
        for m in mans:
            i0 = int(np.searchsorted(t, m.t_start - TRIM_WINDOW)) if len(t) else 0
            i1 = max(int(np.searchsorted(t, m.t_start)), i0 + 1) if len(t) else 0
            measured = measured_configuration(ch, i0, i1) if len(t) else {}
            match, _ = match_configuration(candidates, measured, preferred=preferred)
            cond = flight_condition(ch, i0, i1, mass=match.mass if match else None,
                                    cg_mac=match.cg_mac if match else None,
                                    fuel=match.fuel if match else None)  # fmt: skip
            out[m.id] = {
                "configuration_id": match.id if match else None,
                "mass": cond["mass"],
                "cg_mac": cond["cg_mac"],
            }
        return out

    return derive


def set_record(catalog: Catalog, record_id: int, **kw: Any) -> dict[str, Any]:
    """Move the record and re-derive its maneuvers: ``ftdb.lifecycle.set_record`` with this
    module's re-derivation (keywords ``aircraft``, ``flight``, ``configuration``, ``user``)."""
    return _set_record(catalog, record_id, derive=_derive(catalog), **kw)
