"""Predicted response and expected accuracy of a design, before flight.

* :func:`predict_response` simulates a design on the linear models of :mod:`.models` (built
  from predicted derivatives or estimates) and reports peak excursions (alpha, q, theta, nz;
  beta, p, r, phi, ny) against configured limits, with the amplitude scale that would just
  reach the tightest limit (the models are linear).
* :func:`cramer_rao_bounds` gives the Cramer-Rao bounds a maneuver with this input would give
  the derivatives by output error: Fisher information M = sum_k S_k' R^-1 S_k from output
  sensitivities S = dy/dtheta (central differences of the simulation) and an assumed
  measurement-noise covariance R = diag(sigma^2); bounds = sqrt(diag(M^-1)).
  Klein & Morelli, *Aircraft System Identification* (AIAA 2006), sections 6.2 and 9.1;
  Jategaonkar, *Flight Vehicle System Identification* (2015), sections 4.8 and 2.5.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .designs import Design
from .models import AircraftModel, LinearModel

__all__ = [
    "DEFAULT_NOISE",
    "DEFAULT_PARAMETERS",
    "Assessment",
    "CramerRaoBounds",
    "PredictedResponse",
    "assess",
    "compare",
    "cramer_rao_bounds",
    "predict_response",
]

_DEG = np.pi / 180.0

#: Assumed 1-sigma measurement noise per output [m/s, rad, rad/s, or load factor 1].
DEFAULT_NOISE: dict[str, float] = {
    "vtas": 0.5,
    "alpha": 0.1 * _DEG,
    "q": 0.1 * _DEG,
    "theta": 0.1 * _DEG,
    "nz": 0.01,
    "beta": 0.1 * _DEG,
    "p": 0.1 * _DEG,
    "r": 0.1 * _DEG,
    "phi": 0.1 * _DEG,
    "ny": 0.01,
}

#: Derivatives whose bounds are computed by default, per model axis.
DEFAULT_PARAMETERS: dict[str, tuple[str, ...]] = {
    "longitudinal": ("CLa", "CLde", "Cma", "Cmq", "Cmde"),
    "lateral": (
        "CYb", "CYdr", "Clb", "Clp", "Clr", "Clda", "Cldr", "Cnb", "Cnp", "Cnr", "Cnda", "Cndr",
    ),
}  # fmt: skip


def _linear(model: AircraftModel | LinearModel) -> LinearModel:
    return model.linear() if isinstance(model, AircraftModel) else model


def _inputs_for(design: Design, lin: LinearModel) -> tuple[np.ndarray, list[str]]:
    """Input matrix (n, n_inputs) of a linear model from a design's axes (others zero)."""
    u = np.zeros((design.signals.shape[0], len(lin.inputs)))
    used = []
    for j, name in enumerate(lin.inputs):
        if name in design.axes:
            u[:, j] = design.signals[:, design.axes.index(name)]
            used.append(name)
    return u, used


@dataclass(frozen=True, eq=False)
class PredictedResponse:
    """Simulated outputs of a design and their peak excursions.

    ``outputs`` name -> array over ``time`` [s]; ``peak`` name -> max |y| [rad, rad/s, 1];
    ``limits`` the configured limits; ``exceeded`` outputs over their limit;
    ``amplitude_scale`` factor on the design amplitude that brings the worst output to its
    limit (None without limits).
    """

    time: np.ndarray
    outputs: Mapping[str, np.ndarray]
    peak: Mapping[str, float]
    limits: Mapping[str, float]
    exceeded: tuple[str, ...]
    amplitude_scale: float | None
    warnings: tuple[str, ...]

    def to_dict(self) -> dict:
        """JSON-serialisable summary (no time histories)."""
        return {
            "peak": dict(self.peak),
            "limits": dict(self.limits),
            "exceeded": list(self.exceeded),
            "amplitude_scale": self.amplitude_scale,
            "warnings": list(self.warnings),
        }


def predict_response(
    design: Design,
    models: AircraftModel | LinearModel | Sequence[AircraftModel | LinearModel],
    *,
    limits: Mapping[str, float] | None = None,
    trail: float = 0.0,
) -> PredictedResponse:
    """Response of ``models`` (one or several, e.g. longitudinal and lateral) to ``design``.

    ``trail`` [s] of trim input is appended to see the response settle; ``limits`` name ->
    largest allowed |excursion| from trim (e.g. {"alpha": 0.05, "nz": 0.5, "phi": 0.5}).
    """
    if isinstance(models, AircraftModel | LinearModel):
        models = [models]
    d = design.padded(trail=trail) if trail else design
    outputs: dict[str, np.ndarray] = {}
    warnings: list[str] = []
    driven: set[str] = set()
    for m in models:
        lin = _linear(m)
        u, used = _inputs_for(d, lin)
        driven.update(used)
        y = lin.simulate(u, d.sample_rate)
        for i, name in enumerate(lin.outputs):
            outputs[name] = y[:, i]
    for a in d.axes:
        if a not in driven:
            warnings.append(f"no model takes the input {a}; its response is not predicted")
    peak = {k: float(np.max(np.abs(v))) for k, v in outputs.items()}
    limits = dict(limits or {})
    exceeded = tuple(k for k, lim in limits.items() if k in peak and peak[k] > lim)
    for k in exceeded:
        warnings.append(f"predicted |{k}| {peak[k]:.3g} exceeds the limit {limits[k]:.3g}")
    scales = [lim / peak[k] for k, lim in limits.items() if k in peak and peak[k] > 0]
    return PredictedResponse(
        time=d.time,
        outputs=outputs,
        peak=peak,
        limits=limits,
        exceeded=exceeded,
        amplitude_scale=min(scales) if scales else None,
        warnings=tuple(warnings),
    )


@dataclass(frozen=True, eq=False)
class CramerRaoBounds:
    """Expected 1-sigma Cramer-Rao bounds of derivatives (per rad) for a design.

    ``std`` inf marks a parameter the design does not excite; ``relative`` = std / |value|;
    ``correlation`` from M^-1; ``fisher`` the information matrix M.
    """

    parameters: tuple[str, ...]
    values: np.ndarray
    std: np.ndarray
    relative: np.ndarray
    correlation: np.ndarray
    fisher: np.ndarray
    outputs: tuple[str, ...]
    noise: Mapping[str, float]

    def as_dict(self) -> dict[str, float]:
        """Parameter name -> bound."""
        return dict(zip(self.parameters, self.std.tolist(), strict=True))

    def to_dict(self) -> dict:
        """JSON-serialisable summary."""
        return {
            "parameters": list(self.parameters),
            "values": self.values.tolist(),
            "std": [None if not np.isfinite(s) else s for s in self.std.tolist()],
            "relative": [None if not np.isfinite(s) else s for s in self.relative.tolist()],
            "outputs": list(self.outputs),
            "noise": dict(self.noise),
        }


def _sensitivities(
    model: AircraftModel,
    u: np.ndarray,
    sample_rate: float,
    params: Sequence[str],
    rows: list[int],
    rel_step: float,
) -> np.ndarray:
    """dy/dtheta by central differences; shape (n, n_outputs_used, n_params)."""
    s = np.zeros((u.shape[0], len(rows), len(params)))
    for j, p in enumerate(params):
        v = float(model.derivatives.get(p, 0.0))
        h = rel_step * max(abs(v), 1e-2)
        yp = model.linear({p: v + h}).simulate(u, sample_rate)[:, rows]
        ym = model.linear({p: v - h}).simulate(u, sample_rate)[:, rows]
        s[:, :, j] = (yp - ym) / (2.0 * h)
    return s


def cramer_rao_bounds(
    design: Design,
    model: AircraftModel,
    *,
    parameters: Sequence[str] | None = None,
    noise: Mapping[str, float] | None = None,
    outputs: Sequence[str] | None = None,
    trail: float = 0.0,
    biases: bool = False,
    rel_step: float = 1e-4,
) -> CramerRaoBounds:
    """Expected Cramer-Rao bounds of ``parameters`` for output-error estimation from ``design``.

    ``noise`` output -> 1-sigma [output unit] (defaults :data:`DEFAULT_NOISE`), ``outputs``
    the measured outputs (default: all of the model's), ``trail`` [s] of trim appended,
    ``biases`` adds one output bias per output as a nuisance parameter. White Gaussian noise
    is assumed, so the bounds are the best achievable (real residuals are coloured).
    """
    lin = model.linear()
    params = tuple(parameters or DEFAULT_PARAMETERS[model.axis])
    outs = tuple(outputs or lin.outputs)
    rows = [lin.outputs.index(o) for o in outs]
    sig = {**DEFAULT_NOISE, **(noise or {})}
    missing = [o for o in outs if o not in sig]
    if missing:
        raise ValueError(f"no measurement noise for output(s) {', '.join(missing)}: pass noise=")
    w = np.array([1.0 / sig[o] ** 2 for o in outs])
    d = design.padded(trail=trail) if trail else design
    u, _ = _inputs_for(d, lin)
    s = _sensitivities(model, u, d.sample_rate, params, rows, rel_step)
    if biases:
        n = s.shape[0]
        s = np.concatenate([s, np.broadcast_to(np.eye(len(outs)), (n, len(outs), len(outs)))], 2)
    fisher = np.einsum("kip,i,kiq->pq", s, w, s)
    npar = fisher.shape[0]
    diag = np.diag(fisher)
    ok = diag > 1e-12 * max(float(diag.max()), 1e-300)
    cov = np.full((npar, npar), np.nan)
    idx = np.flatnonzero(ok)
    cov[np.ix_(idx, idx)] = np.linalg.pinv(fisher[np.ix_(idx, idx)])
    std_all = np.where(ok, np.sqrt(np.abs(np.diag(cov))), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std_all, std_all)
    std = std_all[: len(params)]
    values = np.array([float(model.derivatives.get(p, 0.0)) for p in params])
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = std / np.abs(values)
    return CramerRaoBounds(
        parameters=params,
        values=values,
        std=std,
        relative=rel,
        correlation=corr[: len(params), : len(params)],
        fisher=fisher,
        outputs=outs,
        noise={o: sig[o] for o in outs},
    )


@dataclass(frozen=True, eq=False)
class Assessment:
    """A design's predicted response and expected Cramer-Rao bounds (per model axis)."""

    response: PredictedResponse
    bounds: Mapping[str, CramerRaoBounds]

    def to_dict(self) -> dict:
        """JSON-serialisable summary."""
        return {
            "response": self.response.to_dict(),
            "bounds": {k: v.to_dict() for k, v in self.bounds.items()},
        }


def assess(
    design: Design,
    models: AircraftModel | Sequence[AircraftModel],
    *,
    limits: Mapping[str, float] | None = None,
    noise: Mapping[str, float] | None = None,
    trail: float = 0.0,
) -> Assessment:
    """Predicted excursions and expected bounds of a design, for comparing designs before flight.

    Bounds are computed for each model whose inputs the design drives.
    """
    if isinstance(models, AircraftModel):
        models = [models]
    response = predict_response(design, models, limits=limits, trail=trail)
    bounds = {}
    for m in models:
        lin = m.linear()
        if any(i in design.axes for i in lin.inputs):
            bounds[m.axis] = cramer_rao_bounds(design, m, noise=noise, trail=trail)
    return Assessment(response=response, bounds=bounds)


def compare(
    designs: Mapping[str, Design],
    models: AircraftModel | Sequence[AircraftModel],
    *,
    limits: Mapping[str, float] | None = None,
    noise: Mapping[str, float] | None = None,
    trail: float = 0.0,
) -> list[dict]:
    """One row per named design: kind, duration [s], peak excursions, limit check and the
    expected bound of every derivative (``crb.<axis>.<name>``), for choosing before flight."""
    rows = []
    for name, design in designs.items():
        a = assess(design, models, limits=limits, noise=noise, trail=trail)
        row: dict = {
            "name": name,
            "kind": design.kind,
            "duration": design.duration + trail,
            "exceeded": list(a.response.exceeded),
            "amplitude_scale": a.response.amplitude_scale,
        }
        row.update({f"peak.{k}": v for k, v in a.response.peak.items()})
        for axis, b in a.bounds.items():
            row.update({f"crb.{axis}.{p}": s for p, s in b.as_dict().items()})
        rows.append(row)
    return rows
