"""Flight condition of a maneuver from its trim segment (docs/domain.md §3), SI units.

Means over the trim window before the input of: pressure altitude h [m], mach, vcas, vtas,
veas [m/s], qbar [Pa], trim alpha [rad] (alpha at the CG, else the vane), load factor
(nz, else -az/g0). Mass [kg] and CG (fraction of MAC) come from the configuration; when a
fuel channel exists the mass follows the fuel burnt since the record start (or, when the
configuration states its fuel ``fuel`` [kg], mass = mass - fuel + fuel on board).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ftdb.atmosphere import G0

__all__ = ["flight_condition"]

_MEANS = ("mach", "vcas", "vtas", "veas", "qbar")


def _mean(x: np.ndarray | None, i0: int, i1: int) -> float | None:
    if x is None:
        return None
    seg = np.asarray(x[i0:i1], dtype=np.float64)
    seg = seg[np.isfinite(seg)]
    return float(seg.mean()) if len(seg) else None


def _first_finite(x: np.ndarray, chunk: int = 4096) -> float | None:
    """The first finite value of x, scanning in growing chunks (the record start is usually
    finite, so this rarely reads more than one chunk)."""
    lo = 0
    while lo < len(x):
        ok = np.flatnonzero(np.isfinite(x[lo : lo + chunk]))
        if len(ok):
            return float(x[lo + ok[0]])
        lo += chunk
        chunk *= 2
    return None


def flight_condition(
    ch: Mapping[str, np.ndarray],
    i0: int,
    i1: int,
    *,
    mass: float | None = None,
    cg_mac: float | None = None,
    fuel: float | None = None,
) -> dict[str, float | None]:
    """Condition keys of ``ftdb.maneuvers.CONDITION_FIELDS`` over samples [i0, i1)."""
    i1 = max(i1, i0 + 1)
    out: dict[str, float | None] = {"altitude": _mean(ch.get("h"), i0, i1)}
    for k in _MEANS:
        out[k] = _mean(ch.get(k), i0, i1)
    alpha = ch.get("alpha") if ch.get("alpha") is not None else ch.get("alpha_vane")
    out["alpha_trim"] = _mean(alpha, i0, i1)
    nz = _mean(ch.get("nz"), i0, i1)
    if nz is None and (az := _mean(ch.get("az"), i0, i1)) is not None:
        nz = -az / G0
    out["load_factor"] = nz
    m = mass
    fm = ch.get("fuel_mass")
    if m is not None and fm is not None:
        now = _mean(fm, i0, i1)
        if now is not None:
            if fuel is not None:
                m = mass - fuel + now
            elif (start := _first_finite(np.asarray(fm, dtype=np.float64))) is not None:
                m = mass - (start - now)
    out["mass"] = m
    out["cg_mac"] = cg_mac
    return out
