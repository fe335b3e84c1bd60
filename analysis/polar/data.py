"""Input container: one drag maneuver's time histories (SI units, canonical channel names)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from analysis.polar.errors import PolarError

__all__ = ["PolarManeuver"]

_REQUIRED = ("time", "ax", "az", "alpha", "qbar", "mach")
_OPTIONAL = ("ay", "beta", "p", "q", "r", "phi", "theta", "vtas", "h")


@dataclass(frozen=True, eq=False)
class PolarManeuver:
    """Time histories of one maneuver, all arrays of one length, SI units.

    time [s]; ax, ay, az specific force at the CG [m/s^2]; alpha, beta [rad]; qbar [Pa];
    mach [1]; mass [kg] (scalar or per sample); thrust [N] along the thrust line (None when
    the maneuver has no thrust data); p, q, r [rad/s]; phi, theta [rad]; vtas [m/s];
    h pressure altitude [m]. Pass compatibility-corrected channels where they exist.
    Optional channels left as None are treated as: ay, beta = 0; rates = not checked.
    The model-based method also needs phi, theta, vtas and h.
    """

    name: str
    time: np.ndarray
    ax: np.ndarray
    az: np.ndarray
    alpha: np.ndarray
    qbar: np.ndarray
    mach: np.ndarray
    mass: np.ndarray
    thrust: np.ndarray | None = None
    ay: np.ndarray | None = None
    beta: np.ndarray | None = None
    p: np.ndarray | None = None
    q: np.ndarray | None = None
    r: np.ndarray | None = None
    phi: np.ndarray | None = None
    theta: np.ndarray | None = None
    vtas: np.ndarray | None = None
    h: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.time).size
        if n < 2:
            raise PolarError(f"maneuver {self.name!r} has fewer than 2 samples")
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if value is None:
                if f.name in _REQUIRED:
                    raise PolarError(f"maneuver {self.name!r} lacks channel {f.name!r}")
                continue
            arr = np.asarray(value, dtype=float)
            if f.name == "mass" and arr.ndim == 0:
                arr = np.full(n, float(arr))
            arr = arr.ravel()
            if arr.size != n:
                raise PolarError(
                    f"maneuver {self.name!r}: channel {f.name!r} has {arr.size} samples, "
                    f"time has {n}"
                )
            object.__setattr__(self, f.name, arr)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time.size)

    def channel(self, name: str, default: float | None = None) -> np.ndarray:
        """Channel ``name`` as an array; ``default`` fills a missing optional channel."""
        value = getattr(self, name)
        if value is None:
            if default is None:
                raise PolarError(f"maneuver {self.name!r} lacks channel {name!r}")
            return np.full(self.n, float(default))
        return value

    def has_thrust(self) -> bool:
        """True when thrust data exist and at least one sample is finite."""
        return self.thrust is not None and bool(np.any(np.isfinite(self.thrust)))

    def require_thrust(self) -> None:
        """PolarError naming the maneuver when it has no thrust data (see ``has_thrust``)."""
        if not self.has_thrust():
            raise PolarError(
                f"maneuver {self.name!r} has no thrust data (channel 'thrust' missing or all NaN); "
                "compute it from the aircraft's [thrust] table (analysis.thrust.ThrustTable)"
            )

    @classmethod
    def from_arrays(cls, name: str, **channels: ArrayLike | None) -> PolarManeuver:
        """Build from keyword arrays, ignoring channels this container does not know."""
        known = {f.name for f in fields(cls)}
        return cls(name=name, **{k: v for k, v in channels.items() if k in known})
