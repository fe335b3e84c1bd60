"""Result dataclasses of the compatibility check."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .config import SensorGeometry

__all__ = ["ChannelFit", "CompatibilityResult", "LimitCheck", "ParameterEstimate"]


@dataclass(frozen=True)
class ParameterEstimate:
    """One parameter: value, standard error (NaN when fixed), unit.

    ``std_error`` is the Cramér-Rao bound with the input-noise share and the consider part
    of the fixed parameters' prior uncertainty (``CompatibilityResult.considered``);
    ``std_error_plain`` the same without the consider part (``None`` when not computed).

    ``channel`` is the sensor channel the parameter belongs to (``None`` for states and
    wind); ``window`` the time-window index of a per-window parameter in a whole-record fit
    (``None`` for sensor parameters and single-maneuver fits); ``reason`` why a parameter of
    the default free set was fixed (not identifiable from this maneuver), else ``None``.
    """

    name: str
    value: float
    std_error: float
    unit: str
    free: bool
    channel: str | None = None
    window: int | None = None
    reason: str | None = None
    std_error_plain: float | None = None


@dataclass(frozen=True)
class ChannelFit:
    """Fit of one output channel: residual RMS (channel unit), sample count, Theil inequality
    coefficient (0 = perfect, < 0.3 usually acceptable); ``source`` is the measured channel name
    (for example ``alpha_vane`` for output ``alpha``)."""

    name: str
    source: str
    rms: float
    n_samples: int
    tic: float


@dataclass(frozen=True)
class LimitCheck:
    """One verdict item: ``kind`` is ``bias``, ``scale`` (value = K - 1), ``residual_rms`` or
    ``convergence``; ``verdict`` one of ftdb.vocab.VERDICTS."""

    name: str
    kind: str
    channel: str | None
    value: float
    std_error: float
    limit: float
    verdict: str
    message: str


@dataclass(frozen=True)
class CompatibilityResult:
    """Outcome of a flight-path reconstruction over one maneuver or a whole record.

    ``predicted``: model outputs as the sensors read them (with the estimated sensor errors);
    ``reconstructed``: estimated true signals at the CG (alpha, beta, vtas, phi, theta, psi, h,
    u, v, w and the corrected inputs ax ay az p q r); ``corrected``: the measured channels with
    the estimated sensor errors removed (see ``apply_corrections``); ``measured``: the output
    channels used, by model output name (``alpha`` for ``alpha_vane``). All arrays have the
    length of ``t``. ``covariance`` is over ``covariance_names`` (the free parameters;
    per-window ones suffixed ``@k`` in whole-record fits), with the consider part of the fixed
    parameters in ``considered`` (name -> prior standard deviation); ``covariance_plain``
    without it (``None`` when not computed).
    """

    t: np.ndarray
    parameters: tuple[ParameterEstimate, ...]
    fits: tuple[ChannelFit, ...]
    checks: tuple[LimitCheck, ...]
    verdict: str
    predicted: Mapping[str, np.ndarray]
    reconstructed: Mapping[str, np.ndarray]
    corrected: Mapping[str, np.ndarray]
    covariance: np.ndarray
    covariance_names: tuple[str, ...]
    converged: bool
    iterations: int
    geometry: SensorGeometry
    gravity: float
    channel_sources: Mapping[str, str] = field(default_factory=dict)
    windows: tuple[tuple[float, float], ...] = ()
    warnings: tuple[str, ...] = ()
    measured: Mapping[str, np.ndarray] = field(default_factory=dict)
    covariance_plain: np.ndarray | None = None
    considered: Mapping[str, float] = field(default_factory=dict)

    def parameter(self, name: str, window: int | None = None) -> ParameterEstimate:
        """The estimate named ``name`` (of window ``window`` for per-window parameters)."""
        for p in self.parameters:
            if p.name == name and (window is None or p.window == window):
                return p
        raise KeyError(name)

    def value(self, name: str, window: int | None = None) -> float:
        """Value of parameter ``name`` (SI)."""
        return self.parameter(name, window).value

    def std_error(self, name: str, window: int | None = None) -> float:
        """Standard error of parameter ``name``, consider part included (NaN when fixed)."""
        return self.parameter(name, window).std_error

    def std_error_plain(self, name: str, window: int | None = None) -> float:
        """Standard error of parameter ``name`` without the consider part (the Cramér-Rao
        bound with the input-noise share); ``std_error`` when not computed."""
        p = self.parameter(name, window)
        return p.std_error if p.std_error_plain is None else p.std_error_plain

    def sensor_values(self) -> dict[str, float]:
        """Sensor-error parameters (biases, scale factors) by name, free and fixed."""
        return {p.name: p.value for p in self.parameters if p.channel is not None}

    def signals(self) -> dict[str, np.ndarray]:
        """Time histories for storing beside the check: per output, the measured channel under
        its source name (``alpha_vane``) and the model output as ``<source>_reconstructed``
        (the dashboard's measured/model pairs); all on ``t``."""
        out: dict[str, np.ndarray] = {}
        for name, y in self.predicted.items():
            src = self.channel_sources.get(name, name)
            if name in self.measured:
                out[src] = self.measured[name]
            out[f"{src}_reconstructed"] = y
        return out

    @property
    def unidentified(self) -> dict[str, str]:
        """Parameters of the default free set fixed because this maneuver cannot identify
        them: name -> reason (their values are in ``parameters``, ``free=False``)."""
        return {p.name: p.reason for p in self.parameters if p.reason}

    def correlation(self) -> np.ndarray:
        """Correlation matrix of the free parameters (order of ``covariance_names``)."""
        sd = np.sqrt(np.diag(self.covariance))
        return self.covariance / np.outer(sd, sd)

    def summary(self) -> dict[str, Any]:
        """Plain JSON-serialisable summary, for storing as a check result."""

        def num(x: float) -> float | None:
            return None if not np.isfinite(x) else float(x)

        return {
            "verdict": self.verdict,
            "converged": self.converged,
            "iterations": self.iterations,
            "channels": dict(self.channel_sources),
            "windows": [list(w) for w in self.windows],
            "parameters": [
                {
                    "name": p.name,
                    "value": num(p.value),
                    "std_error": num(p.std_error),
                    "std_error_plain": num(
                        p.std_error if p.std_error_plain is None else p.std_error_plain
                    ),
                    "unit": p.unit,
                    "free": p.free,
                    "channel": p.channel,
                    "window": p.window,
                    "reason": p.reason,
                }
                for p in self.parameters
            ],
            "fits": [
                {
                    "name": f.name,
                    "source": f.source,
                    "rms": num(f.rms),
                    "n": f.n_samples,
                    "tic": num(f.tic),
                }
                for f in self.fits
            ],
            "checks": [
                {
                    "name": c.name,
                    "kind": c.kind,
                    "channel": c.channel,
                    "value": num(c.value),
                    "std_error": num(c.std_error),
                    "limit": num(c.limit),
                    "verdict": c.verdict,
                    "message": c.message,
                }
                for c in self.checks
            ],
            "considered": {k: num(v) for k, v in self.considered.items()},
            "warnings": list(self.warnings),
        }
