"""Fixed-step integration of a model over a maneuver, batched over parameter sets.

Scheme (stated for every estimator: output error, stabilised output error, filter error's
Kalman passes, fit quality and ``simulate``): classical 4th-order Runge-Kutta with the step
equal to the data sample interval; the inputs at the step midpoints (the 2nd and 3rd RK4
stages) come from ``interpolation``:

- ``"linear"`` (default): the mean of the two neighbouring samples, error dt^2 u''/8;
- ``"cubic"``: the 4-point cubic through the samples k-1 .. k+2,
  (-u[k-1] + 9 u[k] + 9 u[k+1] - u[k+2]) / 16, error O(dt^4) for a smooth input (linear in the
  first and last interval);
- ``"hold"``: the sample at the step start (the 4th stage too).

Measured states of the stabilised equations take the cubic midpoints (held with ``"hold"``).
Output equations are evaluated at the samples, vectorised over time. Accuracy
(``tests/test_integration_accuracy.py``, docs/models.md "Integration accuracy"): on a smooth,
noise-free input (a multisine) the cubic midpoints return a textbook linear model's
derivatives within 0.001 %, linear ones within 0.26 %. Linear stays the default: on the demo
flights the simulator's surfaces move linearly between the samples, and the cubic smooths the
control sensors' noise less (on a demo-like light aircraft Clb, Clp, Clda move by +0.7-0.9 SE
and their rms error grows from 2.5-2.7 to 2.8-3.0 SE); an input with a corner between two
samples (a command step through an actuator lag) is no better reconstructed by either.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from analysis.estimation.data import AircraftConstants, Maneuver
from analysis.estimation.differentiate import smooth
from analysis.estimation.errors import EstimationError
from analysis.estimation.models.base import Model, SignalView

INTERPOLATIONS = ("linear", "cubic", "hold")


def check_interpolation(interpolation: str) -> None:
    """Refuse an unknown input interpolation."""
    if interpolation not in INTERPOLATIONS:
        raise EstimationError(
            f"interpolation must be one of {', '.join(INTERPOLATIONS)}, not {interpolation!r}"
        )


def midpoints(v: np.ndarray, interpolation: str) -> np.ndarray:
    """Values of a sampled signal at the midpoints of its N - 1 sample intervals.

    "hold": the sample at the interval start; "linear": the mean of the two neighbours;
    "cubic": the 4-point cubic through the samples k-1 .. k+2, (-v[k-1] + 9 v[k] + 9 v[k+1]
    - v[k+2]) / 16 (error O(dt^4) for a smooth signal), linear in the two end intervals."""
    v = np.asarray(v, dtype=float)
    if interpolation == "hold":
        return v[:-1]
    mid = 0.5 * (v[:-1] + v[1:])
    if interpolation == "cubic" and v.shape[0] >= 4:
        mid[1:-1] = (-v[:-3] + 9.0 * v[1:-2] + 9.0 * v[2:-1] - v[3:]) / 16.0
    return mid


@dataclass(frozen=True)
class Prepared:
    """A maneuver made ready for one model: input histories, measured outputs, start states."""

    maneuver: Maneuver
    inputs: dict[str, np.ndarray]
    step_inputs: tuple[dict[str, float], ...]
    mid_inputs: tuple[dict[str, float], ...]
    z: np.ndarray  # (N, ny) measured outputs in model units
    x0: np.ndarray  # (nx,) initial states from the (smoothed) measured state channels
    view: SignalView
    dt: float
    mid_columns: dict[str, np.ndarray] | None = None  # inputs at the integration midpoints
    interpolation: str = "linear"

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.maneuver.n


@dataclass(frozen=True)
class Stacked:
    """Several maneuvers (same sample interval) integrated as one batch: per-step input arrays
    over the batch rows, shorter maneuvers padded with their last input sample."""

    n: int
    dt: float
    step_inputs: tuple[dict[str, np.ndarray | float], ...]
    mid_inputs: tuple[dict[str, np.ndarray | float], ...]
    rows: tuple[slice, ...]


def stack_prepared(
    preps: Sequence[Prepared], rows: Sequence[int], interpolation: str | None = None
) -> Stacked:
    """One batch for ``preps`` with ``rows[i]`` batch rows for maneuver i, the midpoint
    inputs by ``interpolation`` (default: the one the maneuvers were prepared with).

    Per step, an input is a Python float when it is the same on every row (one maneuver, or
    a channel constant over the whole batch), else an array over the batch rows; shorter
    maneuvers are padded with their last input sample."""
    n = max(p.n for p in preps)
    names = list(preps[0].inputs)
    if interpolation is None:
        interpolation = preps[0].interpolation
    check_interpolation(interpolation)

    def mids_of(p: Prepared) -> dict[str, np.ndarray]:
        if p.mid_columns is not None and p.interpolation == interpolation:
            return p.mid_columns
        return {k: midpoints(v, interpolation) for k, v in p.inputs.items()}

    def pad(a: np.ndarray, size: int) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        return np.concatenate([a, np.full(size - a.size, a[-1])]) if a.size < size else a

    mid_src = [mids_of(p) for p in preps]
    if len(preps) == 1 and preps[0].interpolation == interpolation:
        steps, mids = preps[0].step_inputs, preps[0].mid_inputs  # already per-step floats
    elif len(preps) == 1:
        steps = _rows({k: preps[0].inputs[k] for k in names}, n)
        mids = _rows({k: mid_src[0][k] for k in names}, n - 1)
    else:
        step_cols, mid_cols = {}, {}
        for k in names:
            for src, out, size in (
                ([p.inputs[k] for p in preps], step_cols, n),
                ([m[k] for m in mid_src], mid_cols, n - 1),
            ):
                parts = [pad(a, size) for a in src]
                if all(np.all(a == parts[0][0]) for a in parts):
                    out[k] = float(parts[0][0])  # constant over the batch
                else:
                    out[k] = np.concatenate(
                        [
                            np.repeat(a[:, None], r, axis=1)
                            for a, r in zip(parts, rows, strict=True)
                        ],
                        axis=1,
                    )  # (size, nb)

        def per_step(cols: dict[str, object], size: int) -> tuple[dict[str, object], ...]:
            return tuple(
                {k: (v if isinstance(v, float) else v[i]) for k, v in cols.items()}
                for i in range(size)
            )

        steps = per_step(step_cols, n)
        mids = per_step(mid_cols, n - 1)
    slices, start = [], 0
    for r in rows:
        slices.append(slice(start, start + r))
        start += r
    return Stacked(n, preps[0].dt, steps, mids, tuple(slices))


def constants_dict(aircraft: AircraftConstants | Mapping[str, float] | None) -> dict[str, float]:
    """Aircraft constants as the ``c`` mapping of the model equations."""
    if aircraft is None:
        return {}
    if isinstance(aircraft, AircraftConstants):
        return aircraft.as_dict()
    return dict(aircraft)


def prepare(
    model: Model,
    maneuver: Maneuver,
    *,
    constant_inputs: Sequence[str] = (),
    trim_window_s: float = 1.0,
    interpolation: str = "linear",
    smoothing_window_s: float = 0.2,
    need_outputs: bool = True,
    constants: Mapping[str, float] | None = None,
) -> Prepared:
    """Inputs, measurements and initial states of ``maneuver`` for ``model``.

    ``constant_inputs`` (e.g. ``("qbar", "vtas")``) are held at their mean over the first
    ``trim_window_s`` seconds (the trim value). Outputs named ``<x>dot`` missing from the data
    are formed by smoothed differentiation of channel ``<x>``. With ``constants`` (the
    aircraft constants) the model's derived input channels (``Model.input_fn``) are added.
    """
    check_interpolation(interpolation)
    n, dt = maneuver.n, maneuver.dt
    u = model.input_signals(maneuver.signals, maneuver_name=maneuver.name, n=n)
    trim = maneuver.t <= maneuver.t[0] + trim_window_s
    for k in constant_inputs:
        if k not in u:
            raise EstimationError(f"constant input {k!r} is not an input of model {model.name!r}")
        u[k] = np.full(n, float(np.mean(u[k][trim])))
    sig = dict(maneuver.signals)
    sig.update(u)
    view = SignalView(sig, dt, window_s=smoothing_window_s, name=maneuver.name)
    if need_outputs:
        cols = []
        for o in model.outputs:
            if o in maneuver.signals:
                cols.append(maneuver.signals[o])
            elif o.endswith("dot") and o[:-3] in maneuver.signals:
                cols.append(view.dot(o[:-3]))
            else:
                raise EstimationError(
                    f"maneuver {maneuver.name!r} lacks output channel {o!r} of model "
                    f"{model.name!r} (has: {sorted(maneuver.signals)})"
                )
        z = np.stack(cols, axis=-1)
    else:
        z = np.zeros((n, len(model.outputs)))
    x0 = np.zeros(len(model.states))
    for i, ch in enumerate(model.state_channels):
        if ch in maneuver.signals:
            w = min(smoothing_window_s, 0.1 * (maneuver.t[-1] - maneuver.t[0]))
            x0[i] = smooth(maneuver.signals[ch], dt, window_s=max(w, 4 * dt))[0]
    mid_cols = {k: midpoints(v, interpolation) for k, v in u.items()}
    if constants is not None and model.input_fn is not None:
        u = dict(u)
        u.update(_derived(model, u, constants, n))
        mid_cols.update(_derived(model, mid_cols, constants, n - 1))
    names = list(u)
    steps = _rows({k: u[k] for k in names}, n)
    mids = _rows({k: mid_cols[k] for k in names}, n - 1)
    return Prepared(maneuver, u, steps, mids, z, x0, view, dt, mid_cols, interpolation)


def _derived(
    model: Model, u: Mapping[str, np.ndarray], c: Mapping[str, float], n: int
) -> dict[str, np.ndarray]:
    """The model's derived input channels over a whole history (arrays of length n)."""
    out = model.input_fn(u, c)  # type: ignore[misc]
    return {k: np.broadcast_to(np.asarray(v, dtype=float), (n,)) for k, v in out.items()}


def _rows(cols: Mapping[str, np.ndarray], n: int) -> tuple[dict[str, float], ...]:
    """Per-sample dicts of Python floats from columns of length n."""
    names = list(cols)
    if not names:
        return tuple({} for _ in range(n))
    arr = np.stack([np.asarray(cols[k], dtype=float) for k in names], axis=-1)
    return tuple(dict(zip(names, row, strict=True)) for row in arr.tolist())


def integrate(
    model: Model,
    params: Mapping[str, np.ndarray],
    x0: np.ndarray,
    prep: Prepared | Stacked,
    c: Mapping[str, float],
    *,
    interpolation: str = "linear",
    gain: np.ndarray | None = None,
    x_meas: np.ndarray | None = None,
) -> np.ndarray:
    """States (nb, N, nx) for a batch of parameter sets ``params[name]`` (float, or array of
    shape (nb,) for parameters that vary across the batch) and
    initial states ``x0`` (nb, nx), RK4 at the data rate.

    With ``gain`` K (nx, nx) and measured states ``x_meas`` (N, nx) the integrated equations are
    the stabilised ones, x' = f(x, u) + K (x_meas - x) (Jategaonkar 2015, section 9.x).
    """
    f = model.state_fn
    if model.param_transform is not None:
        params = model.param_transform(params)
    n = prep.n
    dt = prep.dt
    x = np.array(x0, dtype=float)
    # time-major storage: out[k] is contiguous; returned as a (nb, N, nx) view
    out = np.empty((n, x.shape[0], x.shape[1]))
    out[0] = x
    steps, mids = prep.step_inputs, prep.mid_inputs
    hold = interpolation == "hold"
    h2, h6 = 0.5 * dt, dt / 6.0
    if gain is None:
        for k in range(n - 1):
            um = mids[k]
            k1 = f(x, steps[k], params, c)
            k2 = f(x + h2 * k1, um, params, c)
            k3 = f(x + h2 * k2, um, params, c)
            k4 = f(x + dt * k3, um if hold else steps[k + 1], params, c)
            acc = k2 + k3  # x + h6 (k1 + 2 k2 + 2 k3 + k4), in place on a fresh array
            acc *= 2.0
            acc += k1
            acc += k4
            acc *= h6
            x = np.add(x, acc, out=out[k + 1])
    else:
        kt = np.asarray(gain, dtype=float).T
        xm = np.asarray(x_meas, dtype=float)  # (N, nx) or (N, nb, nx)
        xmid = midpoints(xm, "hold" if hold else "cubic")
        for k in range(n - 1):
            um = mids[k]
            u1 = um if hold else steps[k + 1]
            x1 = xm[k] if hold else xm[k + 1]
            k1 = f(x, steps[k], params, c) + (xm[k] - x) @ kt
            xa = x + h2 * k1
            k2 = f(xa, um, params, c) + (xmid[k] - xa) @ kt
            xb = x + h2 * k2
            k3 = f(xb, um, params, c) + (xmid[k] - xb) @ kt
            xc = x + dt * k3
            k4 = f(xc, u1, params, c) + (x1 - xc) @ kt
            x = x + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            out[k + 1] = x
    return out.transpose(1, 0, 2)


def outputs(
    model: Model,
    params: Mapping[str, np.ndarray],
    states: np.ndarray,
    prep: Prepared,
    c: Mapping[str, float],
) -> np.ndarray:
    """Model outputs (nb, N, ny) from integrated states (nb, N, nx)."""
    p2 = {k: (v[:, None] if isinstance(v, np.ndarray) else v) for k, v in params.items()}
    if model.param_transform is not None:
        p2 = model.param_transform(p2)
    xdot = model.state_fn(states, prep.inputs, p2, c)
    return model.output_fn(states, xdot, prep.inputs, p2, c)


def simulate(
    model: Model,
    maneuver: Maneuver,
    aircraft: AircraftConstants | Mapping[str, float] | None = None,
    *,
    values: Mapping[str, float] | None = None,
    x0: Sequence[float] | None = None,
    constant_inputs: Sequence[str] = (),
    interpolation: str = "linear",
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate ``model`` with the inputs of ``maneuver``; returns (states (N, nx), outputs
    (N, ny)). Parameter values default to the model's; ``x0`` to the measured states at t0
    (zeros for states without a channel)."""
    c = constants_dict(aircraft)
    model.check_constants(c)
    prep = prepare(
        model,
        maneuver,
        constant_inputs=constant_inputs,
        interpolation=interpolation,
        need_outputs=False,
    )
    vals = model.values()
    vals.update(values or {})
    p = {k: float(v) for k, v in vals.items()}
    x_start = prep.x0 if x0 is None else np.asarray(x0, dtype=float)
    xs = integrate(model, p, x_start[None, :], prep, c, interpolation=interpolation)
    ys = outputs(model, p, xs, prep, c)
    return xs[0], ys[0]
