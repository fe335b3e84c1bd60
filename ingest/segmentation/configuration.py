"""Configuration of a maneuver: flaps, gear and speed brake at trim matched to the aircraft's
configurations.

Measured flap angle df [rad] (mean over the trim window) must lie within ``FLAP_TOL`` of a
configuration's ``flaps_deg``; gear (channel > 0.5 = down) and speed brake (> 0.5 =
extended) must agree where measured. Among matches, the configurations the sidecar or record
names come first, then the first defined. Without discrete channels the record's
configuration is used. When nothing matches, the maneuver gets no configuration
(``configuration_id`` NULL) and a note says what was measured.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["FLAP_TOL", "ConfigurationInfo", "measured_configuration", "match_configuration"]

FLAP_TOL = 2.5  # deg


@dataclass(frozen=True)
class ConfigurationInfo:
    """What segmentation needs of a catalog configuration (mass kg, cg fraction of MAC)."""

    id: int | None
    name: str
    flaps_deg: float = 0.0
    gear: str = "up"
    speed_brake: str = "retracted"
    mass: float | None = None
    cg_mac: float | None = None
    fuel: float | None = None


def measured_configuration(ch: Mapping[str, np.ndarray], i0: int, i1: int) -> dict[str, object]:
    """flaps_deg, gear ('up'/'down'), speed_brake ('retracted'/'extended') seen at trim."""
    out: dict[str, object] = {}
    for key in ("df", "gear", "speed_brake"):
        x = ch.get(key)
        if x is None:
            continue
        seg = np.asarray(x[i0 : max(i1, i0 + 1)], dtype=np.float64)
        seg = seg[np.isfinite(seg)]
        if not len(seg):
            continue
        v = float(np.median(seg))
        if key == "df":
            out["flaps_deg"] = math.degrees(v)
        elif key == "gear":
            out["gear"] = "down" if v > 0.5 else "up"
        else:
            out["speed_brake"] = "extended" if v > 0.5 else "retracted"
    return out


def _gear(v: object) -> str:
    if isinstance(v, bool):
        return "down" if v else "up"
    s = str(v).strip().lower()
    return "down" if s in {"down", "true", "1", "extended", "yes"} else "up"


def _brake(v: object) -> str:
    if isinstance(v, bool):
        return "extended" if v else "retracted"
    s = str(v).strip().lower()
    return "extended" if s in {"extended", "true", "1", "out", "yes"} else "retracted"


def match_configuration(
    candidates: Sequence[ConfigurationInfo],
    measured: Mapping[str, object],
    *,
    preferred: Sequence[str] = (),
) -> tuple[ConfigurationInfo | None, str]:
    """(best configuration or None, note). See the module docstring for the rule."""
    if not candidates:
        return None, "no configurations defined for the aircraft"
    ok = []
    for c in candidates:
        if "flaps_deg" in measured and abs(float(c.flaps_deg) - float(measured["flaps_deg"])) \
                > FLAP_TOL:  # fmt: skip
            continue
        if "gear" in measured and _gear(c.gear) != measured["gear"]:
            continue
        if "speed_brake" in measured and _brake(c.speed_brake) != measured["speed_brake"]:
            continue
        ok.append(c)
    if not measured:
        ok = list(candidates)
    pref = [c for c in ok if c.name in preferred]
    if pref:
        return pref[0], ""
    if not measured:  # an aircraft with one configuration flies in it
        if len(candidates) == 1:
            return candidates[0], ""
        return None, "no discrete channels and no record configuration"
    if ok:
        return ok[0], ""
    seen = ", ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}"
                     for k, v in measured.items())  # fmt: skip
    return None, f"no configuration matches the measured {seen}"
