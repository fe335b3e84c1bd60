"""Fusion of a flight table with the predicted (wind-tunnel) prior, node by node.

Update rule (inverse-variance weighting, the Gaussian posterior of a node given the prior and
the flight estimate as independent measurements):

    w_f = 1 / SE_f^2,  w_p = 1 / SE_p^2
    value = (w_f * flight + w_p * prior) / (w_f + w_p),   SE = (w_f + w_p)^(-1/2)

Where no flight estimate reaches a node the value is the prior and its SE the prior's, exactly.
The prior SE comes from the aircraft file (``[predicted.uncertainty]``, 1-sigma, absolute
per coefficient) or is ``fraction * |prior|`` with an absolute ``floor``
(default 20 % and 0.005).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

#: Default prior SE as a fraction of the predicted value, and its absolute floor.
PRIOR_FRACTION = 0.20
PRIOR_FLOOR = 0.005


def prior_std_error(
    name: str,
    value: float,
    uncertainty: Mapping[str, float] | None = None,
    *,
    fraction: float = PRIOR_FRACTION,
    floor: float = PRIOR_FLOOR,
) -> tuple[float, str]:
    """(prior SE, where it came from: ``"aircraft file"`` or ``"default fraction"``)."""
    u = (uncertainty or {}).get(name)
    if u is not None and np.isfinite(u) and u > 0:
        return float(u), "aircraft file"
    return max(fraction * abs(float(value)), floor), "default fraction"


@dataclass(frozen=True)
class Fused:
    """Fused node values and SEs, and the flight share w_f / (w_f + w_p) (0: prior only)."""

    value: np.ndarray
    std_error: np.ndarray
    flight_weight: np.ndarray


def fuse(
    flight: np.ndarray, flight_se: np.ndarray, prior: np.ndarray, prior_se: np.ndarray
) -> Fused:
    """Inverse-variance fusion (module docstring); NaN flight nodes keep the prior."""
    f = np.asarray(flight, float)
    sf = np.asarray(flight_se, float)
    p = np.broadcast_to(np.asarray(prior, float), f.shape)
    sp = np.broadcast_to(np.asarray(prior_se, float), f.shape)
    if np.any(~np.isfinite(sp) | (sp <= 0)):
        raise ValueError("the prior needs a positive finite SE at every node")
    has = np.isfinite(f) & np.isfinite(sf) & (sf > 0)
    wf = np.where(has, 1.0 / np.where(has, sf, 1.0) ** 2, 0.0)
    wp = 1.0 / sp**2
    value = np.where(has, (wf * np.nan_to_num(f) + wp * p) / (wf + wp), p)
    se = np.where(has, 1.0 / np.sqrt(wf + wp), sp)
    return Fused(value=value, std_error=se, flight_weight=wf / (wf + wp))
