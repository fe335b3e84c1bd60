"""Inputs shared by all estimators: a maneuver's time histories and the aircraft constants."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from analysis.estimation.errors import EstimationError

G0 = 9.80665  # m/s^2, standard gravity


@dataclass(frozen=True)
class AircraftConstants:
    """Geometry [m, m^2], mass [kg], inertias [kg m^2], thrust-line tilt [rad] and
    pitching-moment arm [m], local gravity [m/s^2]. ``thrust_arm`` and ``g`` None leave them
    to the model (a model file's ``[constants]``; gravity else standard gravity)."""

    s: float
    b: float
    cbar: float
    mass: float
    ix: float
    iy: float
    iz: float
    ixz: float = 0.0
    thrust_tilt: float = 0.0
    thrust_arm: float | None = None
    g: float | None = None

    def as_dict(self) -> dict[str, float]:
        """All constants by name (the ``c`` argument of model equations); ``thrust_arm`` and
        ``g`` only when given."""
        out = {
            "s": self.s,
            "b": self.b,
            "cbar": self.cbar,
            "mass": self.mass,
            "ix": self.ix,
            "iy": self.iy,
            "iz": self.iz,
            "ixz": self.ixz,
            "thrust_tilt": self.thrust_tilt,
        }
        out.update(
            {k: v for k, v in (("thrust_arm", self.thrust_arm), ("g", self.g)) if v is not None}
        )
        return out


@dataclass(frozen=True)
class Maneuver:
    """One maneuver: time [s] and canonical channels in SI units (see ``ftdb.vocab``).

    ``signals`` maps channel names (``alpha``, ``q``, ``de``, ``qbar``, ``vtas``, ...) to arrays
    of the same length as ``t``. The time base must be uniform (one data rate).
    """

    t: np.ndarray
    signals: Mapping[str, np.ndarray]
    name: str = ""
    meta: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 10:
            raise EstimationError(f"maneuver {self.name!r}: need a 1-D time array of >= 10 samples")
        dt = np.diff(t)
        if np.any(dt <= 0):
            raise EstimationError(f"maneuver {self.name!r}: time must increase strictly")
        if np.ptp(dt) > 1e-3 * np.mean(dt):
            raise EstimationError(
                f"maneuver {self.name!r}: time base is not uniform (dt from {dt.min():.6g} to "
                f"{dt.max():.6g} s); resample to one data rate first"
            )
        sig = {}
        for k, v in self.signals.items():
            a = np.asarray(v, dtype=float)
            if a.shape != t.shape:
                raise EstimationError(
                    f"maneuver {self.name!r}: channel {k!r} has shape {a.shape}, time has {t.shape}"
                )
            if not np.all(np.isfinite(a)):
                raise EstimationError(f"maneuver {self.name!r}: channel {k!r} has NaN or inf")
            sig[k] = a
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "signals", sig)

    @property
    def dt(self) -> float:
        """Sample interval [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    def has(self, name: str) -> bool:
        """True when the channel is present."""
        return name in self.signals

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise EstimationError(
                f"maneuver {self.name!r} has no channel {name!r} (has: {sorted(self.signals)})"
            ) from None

    def require(self, names: tuple[str, ...] | list[str], purpose: str) -> None:
        """Raise EstimationError naming every channel in ``names`` that is missing."""
        missing = [n for n in names if n not in self.signals]
        if missing:
            raise EstimationError(
                f"maneuver {self.name!r} lacks channel(s) {missing} needed for {purpose} "
                f"(has: {sorted(self.signals)})"
            )

    def with_signals(self, **signals: np.ndarray) -> Maneuver:
        """A copy with channels added or replaced."""
        sig = dict(self.signals)
        sig.update(signals)
        return Maneuver(self.t, sig, self.name, self.meta)

    def slice(self, t0: float, t1: float) -> Maneuver:
        """The samples with t0 <= t <= t1 [s]."""
        m = (self.t >= t0) & (self.t <= t1)
        return Maneuver(self.t[m], {k: v[m] for k, v in self.signals.items()}, self.name, self.meta)
