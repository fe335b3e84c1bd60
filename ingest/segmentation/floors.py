"""Absolute floors of the noise-relative tests of segmentation, in the channel's SI unit.

Noise is estimated from the data (median absolute first difference), so an exactly constant
or noise-free channel has a noise estimate of 0 and a test of the form ``x <= k * sigma``
would compare round-off with zero. Every such test uses ``max(k * sigma, floor)`` instead,
with the floor of the channel's kind below (docs/segmentation.md lists them).
"""

from __future__ import annotations

import math

__all__ = ["NOISE_FLOOR", "STILL_FLOOR", "noise_floor", "still_floor"]

DEG = math.pi / 180.0

STILL_FLOOR: dict[str, float] = {
    "de": 0.05 * DEG,
    "da": 0.05 * DEG,
    "dr": 0.05 * DEG,
    "df": 0.05 * DEG,
    "throttle": 0.002,
}
"""Std of a control's 0.3-s change [rad, or throttle fraction 0-1] below which it is still
(held), whatever its estimated noise: 0.05 deg for surfaces and flaps, 0.2 % for throttle."""

NOISE_FLOOR: dict[str, float] = {
    "p": 0.005 * DEG,
    "q": 0.005 * DEG,
    "r": 0.005 * DEG,
}
"""Least noise sigma [rad/s] of a response rate in a signal-to-noise ratio (a rate-gyro
resolution of 0.005 deg/s): a noise-free response is rated on its size, not divided by 0."""


def still_floor(control: str) -> float:
    """The still floor of a control (0 for a channel without one)."""
    return STILL_FLOOR.get(control, 0.0)


def noise_floor(channel: str) -> float:
    """The noise-sigma floor of a response channel (0 for a channel without one)."""
    return NOISE_FLOOR.get(channel, 0.0)
