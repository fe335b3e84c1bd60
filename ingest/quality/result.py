"""Check result and thresholds shared by the data-quality checks."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

__all__ = ["CheckResult", "Thresholds", "worst"]

_RANK = {"pass": 0, "warn": 1, "fail": 2}


@dataclass(frozen=True)
class CheckResult:
    """One named check on a group's time base or on one channel: verdict and its figures."""

    name: str
    verdict: str
    figures: Mapping[str, Any] = field(default_factory=dict)
    message: str = ""
    channel: str | None = None
    group: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable dict."""
        return {
            "name": self.name,
            "verdict": self.verdict,
            "channel": self.channel,
            "group": self.group,
            "figures": dict(self.figures),
            "message": self.message,
        }


def worst(verdicts: Any) -> str:
    """The worst of some verdicts ("pass" when there are none)."""
    out = "pass"
    for v in verdicts:
        v = v.verdict if isinstance(v, CheckResult) else v
        if _RANK[v] > _RANK[out]:
            out = v
    return out


@dataclass(frozen=True)
class Thresholds:
    """Limits of the checks; a profile's ``[quality]`` table overrides any of them.

    Fractions are of the samples of the channel or group; times in s.
    """

    jitter_warn: float = 0.01  # std(dt)/dt_nominal
    jitter_fail: float = 0.10
    gap_factor: float = 1.5  # a step > gap_factor * dt_nominal is a gap
    gap_fail_fraction: float = 0.01  # time lost in gaps within segments / their duration
    segment_gap_s: float = 1.0  # a gap longer than this is a time jump: a new segment starts
    nan_warn_fraction: float = 0.0  # missing samples above this: warn
    nan_fail_fraction: float = 0.05
    frozen_s: float = 2.0  # longest run of identical values
    spike_k: float = 10.0  # spike: both neighbour steps > spike_k * robust step scale
    spike_fail_fraction: float = 1e-3
    range_fail_fraction: float = 1e-3  # out-of-range samples above this: fail (else warn)
    saturation_fraction: float = 0.005  # flat samples at the extreme value
    saturation_min_samples: int = 10

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> Thresholds:
        """Defaults overridden by the known keys of ``data`` (unknown keys raise KeyError)."""
        if not data:
            return cls()
        names = {f.name for f in fields(cls)}
        bad = sorted(k for k in data if k not in names and k != "ranges")
        if bad:
            raise KeyError(f"unknown quality threshold(s) {bad}; known: {sorted(names)}")
        return replace(cls(), **{k: v for k, v in data.items() if k in names})
