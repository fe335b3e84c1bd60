"""Model definition: state and output equations, parameters (free / fixed / absent), registry.

A model is a pair of vectorised functions

    state_fn(x, u, p, c)        -> xdot      x: (..., nx) states
    output_fn(x, xdot, u, p, c) -> y         y: (..., ny) outputs

with ``u`` a mapping of input channels (floats or arrays broadcasting against ``x[..., 0]``),
``p`` a mapping of parameter values (every parameter, absent ones as 0.0) and ``c`` the
aircraft constants (``AircraftConstants.as_dict()``). Estimators call ``state_fn`` once per
integration stage for a whole batch of parameter perturbations at once, and ``output_fn`` once
per time history, so the functions must use numpy broadcasting only (no Python loops over
samples, no in-place writes into ``x``).

Initial states and output biases are nuisance parameters handled by the estimators; they are not
listed here. An optional ``param_transform(p) -> p'`` is applied once per integration (not per
step) so that a model can precompute e.g. a matrix of derivatives from the parameter mapping.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from analysis.estimation.errors import EstimationError

Status = Literal["free", "fixed", "absent"]
StateFn = Callable[..., np.ndarray]
OutputFn = Callable[..., np.ndarray]
InputDefault = float | Callable[[Mapping[str, np.ndarray]], np.ndarray]


@dataclass(frozen=True)
class Parameter:
    """One model parameter: value (start value when free), unit, status and bounds."""

    name: str
    unit: str = "1"
    value: float = 0.0
    status: Status = "free"
    lower: float = -math.inf
    upper: float = math.inf
    description: str = ""

    def __post_init__(self) -> None:
        if self.status not in ("free", "fixed", "absent"):
            raise EstimationError(f"parameter {self.name!r}: unknown status {self.status!r}")
        if not self.lower <= self.upper:
            raise EstimationError(f"parameter {self.name!r}: lower bound above upper bound")


class SignalView(Mapping[str, np.ndarray]):
    """Read-only access to a maneuver's channels, the model's input defaults and smoothed
    derivatives (``view.dot("q")`` [unit/s]) for equation-error targets."""

    def __init__(
        self,
        signals: Mapping[str, np.ndarray],
        dt: float,
        *,
        window_s: float = 0.2,
        name: str = "",
    ) -> None:
        self._s = dict(signals)
        self._dt = dt
        self._window = window_s
        self._name = name
        self._dots: dict[str, np.ndarray] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self._s[key]
        except KeyError:
            raise EstimationError(
                f"maneuver {self._name!r} has no channel {key!r} (has: {sorted(self._s)})"
            ) from None

    def __contains__(self, key: object) -> bool:
        return key in self._s

    def __iter__(self):
        return iter(self._s)

    def __len__(self) -> int:
        return len(self._s)

    def dot(self, key: str) -> np.ndarray:
        """Smoothed time derivative of channel ``key`` (local polynomial, never raw differences);
        a measured ``<key>dot`` channel is used when present."""
        from analysis.estimation.differentiate import smooth_derivative

        if key + "dot" in self._s:
            return self._s[key + "dot"]
        if key not in self._dots:
            self._dots[key] = smooth_derivative(self[key], self._dt, window_s=self._window)
        return self._dots[key]


@dataclass(frozen=True)
class Regression:
    """Equation-error form of one model equation: target = sum_j theta_j * regressor_j.

    ``target`` and each regressor take (SignalView, constants) and return an array over time.
    Fixed parameters are moved to the target side by the estimator; absent ones are dropped.
    """

    name: str
    target: Callable[[SignalView, Mapping[str, float]], np.ndarray]
    regressors: Mapping[str, Callable[[SignalView, Mapping[str, float]], np.ndarray]]
    unit: str = "1"


@dataclass(frozen=True)
class Model:
    """A parametric aircraft model (see the module docstring for the function contract).

    ``constants`` names the aircraft constants the equations use (others may be unknown);
    ``constant_defaults`` gives values for those a caller may leave out (e.g. ``g``);
    ``predicted`` names the parameters to fix at the aircraft's predicted values (absent when
    there is none); ``regressors`` gives, where known, the regressor each parameter
    multiplies (``"de"``, ``"qhat"``, ``"1"`` ...), so a job can tell the terms of an input.
    """

    name: str
    states: tuple[str, ...]
    state_channels: tuple[str, ...]
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    parameters: tuple[Parameter, ...]
    state_fn: StateFn
    output_fn: OutputFn
    constants: tuple[str, ...] = ()
    optional_inputs: Mapping[str, InputDefault] = field(default_factory=dict)
    regressions: tuple[Regression, ...] = ()
    output_units: tuple[str, ...] = ()
    description: str = ""
    param_transform: Callable[[Mapping[str, object]], Mapping[str, object]] | None = None
    input_fn: Callable[[Mapping[str, object], Mapping[str, float]], dict[str, object]] | None = None
    predicted: tuple[str, ...] = ()
    constant_defaults: Mapping[str, float] = field(default_factory=dict)
    regressors: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.state_channels) != len(self.states):
            raise EstimationError(f"model {self.name!r}: one state channel per state needed")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise EstimationError(f"model {self.name!r}: duplicate parameter names")
        if self.output_units and len(self.output_units) != len(self.outputs):
            raise EstimationError(f"model {self.name!r}: one unit per output needed")

    # -- parameters -------------------------------------------------------------------------
    @property
    def parameter_names(self) -> tuple[str, ...]:
        """All parameter names, in definition order."""
        return tuple(p.name for p in self.parameters)

    @property
    def free(self) -> tuple[str, ...]:
        """Names of the free (estimated) parameters."""
        return tuple(p.name for p in self.parameters if p.status == "free")

    def parameter(self, name: str) -> Parameter:
        """The parameter called ``name``."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise EstimationError(
            f"model {self.name!r} has no parameter {name!r} (has: {list(self.parameter_names)})"
        )

    def values(self) -> dict[str, float]:
        """Every parameter's current value (absent ones 0.0)."""
        return {p.name: (0.0 if p.status == "absent" else p.value) for p in self.parameters}

    def with_parameters(
        self,
        values: Mapping[str, float] | None = None,
        *,
        free: Iterable[str] = (),
        fixed: Iterable[str] | Mapping[str, float] = (),
        absent: Iterable[str] = (),
        bounds: Mapping[str, tuple[float, float]] | None = None,
    ) -> Model:
        """A copy with new values, statuses and bounds. ``fixed`` may map names to values."""
        values = dict(values or {})
        if isinstance(fixed, Mapping):
            values.update(fixed)
            fixed = list(fixed)
        status: dict[str, Status] = {}
        for n in free:
            status[n] = "free"
        for n in fixed:
            status[n] = "fixed"
        for n in absent:
            status[n] = "absent"
        bounds = dict(bounds or {})
        for n in list(values) + list(status) + list(bounds):
            self.parameter(n)  # raises for unknown names
        new = []
        for p in self.parameters:
            kw: dict[str, object] = {}
            if p.name in values:
                kw["value"] = float(values[p.name])
            if p.name in status:
                kw["status"] = status[p.name]
            if p.name in bounds:
                kw["lower"], kw["upper"] = (float(v) for v in bounds[p.name])
            new.append(replace(p, **kw) if kw else p)
        return replace(self, parameters=tuple(new))

    # -- inputs -----------------------------------------------------------------------------
    def input_signals(
        self,
        signals: Mapping[str, np.ndarray],
        *,
        maneuver_name: str = "",
        n: int | None = None,
    ) -> dict[str, np.ndarray]:
        """The model's input time histories from a maneuver's channels (defaults filled in)."""
        missing = [k for k in self.inputs if k not in signals]
        if missing:
            raise EstimationError(
                f"maneuver {maneuver_name!r} lacks input channel(s) {missing} required by model "
                f"{self.name!r} (has: {sorted(signals)})"
            )
        out = {k: np.asarray(signals[k], dtype=float) for k in self.inputs}
        size = n if n is not None else next(iter(out.values())).size if out else None
        for k, default in self.optional_inputs.items():
            if k in signals:
                out[k] = np.asarray(signals[k], dtype=float)
            elif callable(default):
                out[k] = np.broadcast_to(np.asarray(default(signals), dtype=float), (size,)).copy()
            else:
                out[k] = np.full(size, float(default))
        return out

    def check_constants(self, c: Mapping[str, float]) -> None:
        """Raise EstimationError naming missing aircraft constants (those with a default in
        ``constant_defaults`` may be missing)."""
        missing = [k for k in self.constants if k not in c and k not in self.constant_defaults]
        if missing:
            raise EstimationError(f"model {self.name!r} needs aircraft constant(s) {missing}")


# ------------------------------------------------------------------------------------------
# Registry
# ------------------------------------------------------------------------------------------
_REGISTRY: dict[str, Callable[..., Model]] = {}


def _as_parameter(p: Parameter | Sequence | str) -> Parameter:
    if isinstance(p, Parameter):
        return p
    if isinstance(p, str):
        return Parameter(p)
    return Parameter(*p)


def register_model(
    name: str,
    state_fn: StateFn | None = None,
    output_fn: OutputFn | None = None,
    *,
    states: Sequence[str] = (),
    outputs: Sequence[str] = (),
    inputs: Sequence[str] = (),
    parameters: Sequence[Parameter | Sequence | str] = (),
    state_channels: Sequence[str] | None = None,
    constants: Sequence[str] = (),
    optional_inputs: Mapping[str, InputDefault] | None = None,
    regressions: Sequence[Regression] = (),
    factory: Callable[..., Model] | None = None,
    description: str = "",
    replace_existing: bool = False,
) -> Model | None:
    """Register a model under ``name`` without editing the package.

    Either give the two functions and the model's names (returns the Model), or a ``factory``
    callable returning a Model from keyword options (returns None). Parameters may be
    ``Parameter`` objects, ``(name, unit, value)`` tuples or bare names.
    """
    if name in _REGISTRY and not replace_existing:
        raise EstimationError(f"a model named {name!r} is already registered")
    if factory is not None:
        _REGISTRY[name] = factory
        return None
    if state_fn is None or output_fn is None:
        raise EstimationError("register_model needs state_fn and output_fn (or a factory)")
    model = Model(
        name=name,
        states=tuple(states),
        state_channels=tuple(state_channels if state_channels is not None else states),
        outputs=tuple(outputs),
        inputs=tuple(inputs),
        parameters=tuple(_as_parameter(p) for p in parameters),
        state_fn=state_fn,
        output_fn=output_fn,
        constants=tuple(constants),
        optional_inputs=dict(optional_inputs or {}),
        regressions=tuple(regressions),
        description=description,
    )
    _REGISTRY[name] = lambda **kw: model if not kw else model.with_parameters(**kw)
    return model


def get_model(name: str, **options: object) -> Model:
    """A registered model, built with ``options`` (passed to its factory)."""
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise EstimationError(
            f"no model named {name!r} (registered: {sorted(_REGISTRY)})"
        ) from None
    return factory(**options)


def available_models() -> tuple[str, ...]:
    """Names of all registered models."""
    return tuple(sorted(_REGISTRY))
