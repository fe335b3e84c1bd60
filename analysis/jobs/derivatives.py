"""Job: stability and control derivatives of catalog maneuvers, written back as a run.

Reads each maneuver's time histories through ``ftdb.runs.maneuver_data`` (fastest rate
group's time base), geometry from the aircraft and mass / inertias from the maneuver's
configuration (a ``mass`` channel overrides the mass), optionally applies the sensor biases and
scale factors of the maneuver's (or record's) newest passed compatibility check, runs the pure
estimator of ``analysis.estimation`` (output error, equation error, stepwise regression, filter
error or stabilised output error) on all maneuvers together with any registered model
(``analysis.estimation.register_model``), and records via ``ftdb.runs.RunRecorder``: one
estimate per free derivative with its Cramer-Rao (or coloured-residual) standard error, the
fit quality per maneuver, the correlation matrix, the modal characteristics with their
MIL-F-8785C levels (``analysis.modal``) for the aircraft's class, the prediction quality of
held-out validation maneuvers, and one Parquet store file per run with the measured and model
time histories and residuals (``AnalysisRun.store_path``; layout in ``write_series``).
"""

from __future__ import annotations

import contextlib
import importlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from sqlalchemy import select

from analysis.estimation import (
    AircraftConstants,
    EstimationError,
    Maneuver,
    Model,
    available_models,
    get_model,
)
from analysis.jobs.jsonable import finite
from analysis.jobs.lookup import AircraftInfo, maneuver_aircraft, resolve_maneuvers
from ftdb.catalog import Catalog, CatalogError

__all__ = [
    "BUILTIN_MODELS",
    "DerivativesJobResult",
    "accelerations_at_cg",
    "check_request",
    "METHODS",
    "demo_runs",
    "import_plugins",
    "run_derivatives",
    "with_maneuver_constants",
    "write_series",
]

METHODS = ("oe", "ee", "swr", "fem", "soe")
BUILTIN_MODELS = ("short_period", "lateral", "longitudinal")
OPTIONAL = ("thrust", "phi", "theta", "q", "p", "r", "ax", "ay", "az", "mass", "alpha", "beta")
DEFAULT_BIASES = {"short_period": ("q", "az"), "lateral": ("beta", "ay"), "longitudinal": ()}
# Constant terms. A control-position sensor bias or a trim that differs between maneuvers is
# a constant moment: Clda * bias_da is a Cl0. Left out, it biases the derivatives (the demo
# jet's aileron doublet of 0.52 deg with a -0.1 deg aileron bias gave Clda -0.08 for -0.178).
# Output error (oe): Cl0 and Cn0 are estimated per maneuver (MOMENT_BIASES), like the
# initial states and output biases; CY0 is left out because a constant sideslip shift
# (x0[beta] + d, bias[beta] - d, CY0 - CYb d, Cl0 - Clb d, Cn0 - Cnb d) leaves every output
# unchanged when all of them are free (a singular information matrix). Equation error has
# no such shift (beta is a regressor): every equation keeps its constant term there.
DEFAULT_ABSENT = {"lateral": ("CYp", "CYda", "CY0")}
DEFAULT_ABSENT_REGRESSION = {"lateral": ("CYp", "CYda")}
MOMENT_BIASES = {"lateral": ("Cl0", "Cn0")}
FLIGHT_PHASE = {"short_period": "A", "lateral": "A", "longitudinal": "B"}
INERTIAL = ("mass", "ix", "iy", "iz")
# Terms fixed at the aircraft's predicted value ([predicted] of its definition) unless the
# caller frees, fixes or removes them. Cmadot: alpha' = q + Z_alpha alpha + ..., so a short
# period identifies Cmq + Cmadot and Cma + Cmadot Z_alpha cbar/(2V), not Cmadot itself
# (free, it scattered by 20-180 % on the demo). Left out, Cma is that effective value: the
# demo's short-period Cma was 7-37 % too small in magnitude (light clean-aft -0.19 for
# -0.30), the more so the lower the speed and the smaller Cma (Klein & Morelli 2006, sec.
# 6.x and 8.x: alpha-dot derivatives are fixed at predicted values).
PREDICTED_FIXED = {"short_period": ("Cmadot",), "longitudinal": ("Cmadot",)}


@dataclass(frozen=True)
class DerivativesJobResult:
    """What a derivatives job wrote: run id, method, model, estimates with standard errors,
    per-maneuver fit quality, modal characteristics, the maneuvers used, validation quality
    of held-out maneuvers and the store file of the time histories."""

    run_id: int
    method: str
    model: str
    estimates: dict[str, float]
    std_errors: dict[str, float]
    fit: dict[str, dict[str, dict[str, float]]]
    modes: dict[str, Any]
    maneuver_ids: tuple[int, ...]
    poorly_identified: tuple[str, ...] = ()
    validation: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)
    stepwise: dict[str, Any] = field(default_factory=dict)
    store_path: str | None = None
    maneuver_constants: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view."""
        return {
            "run_id": self.run_id,
            "method": self.method,
            "model": self.model,
            "estimates": dict(self.estimates),
            "std_errors": dict(self.std_errors),
            "fit": self.fit,
            "modes": self.modes,
            "maneuver_ids": list(self.maneuver_ids),
            "poorly_identified": list(self.poorly_identified),
            "validation": self.validation,
            "stepwise": self.stepwise,
            "store_path": self.store_path,
            "maneuver_constants": self.maneuver_constants,
        }


def import_plugins(modules: Sequence[str] | None) -> None:
    """Import Python modules by name (e.g. ones that call ``register_model``)."""
    for name in modules or ():
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise EstimationError(f"cannot import model module {name!r}: {exc}") from exc


def _definition_position(definition: Mapping[str, Any] | None) -> tuple[float, ...] | None:
    """``[sensor_positions] accelerometer = [x, y, z]`` [m, body axes from the CG] of an
    aircraft definition, or None."""
    pos = ((definition or {}).get("sensor_positions") or {}).get("accelerometer")
    if pos is None:
        return None
    try:
        xyz = tuple(float(v) for v in pos)
    except (TypeError, ValueError):
        xyz = ()
    if len(xyz) != 3 or not all(np.isfinite(xyz)):
        raise CatalogError(f"sensor_positions.accelerometer must be [x, y, z] in m, not {pos!r}")
    return xyz


def accelerations_at_cg(
    man: Maneuver, position: Sequence[float] | None, *, window_s: float = 0.2
) -> Maneuver:
    """``man`` with its accelerometer channels (ax, ay, az [m/s^2]) moved from the sensor at
    ``position`` [m, body axes from the CG] to the CG.

    The specific force at r is ``a_cg + omegadot x r + omega x (omega x r)`` (Klein & Morelli
    2006, sec. 10.2); the angular accelerations come from smoothed numerical differentiation
    of p, q, r (local cubic over ``window_s``, ``analysis.estimation.differentiate``).
    Unchanged when ``position`` is None or zero, or when p, q or r is not recorded.
    """
    from analysis.estimation.differentiate import smooth_derivative

    if position is None or not any(position) or not all(man.has(c) for c in ("p", "q", "r")):
        return man
    accels = [c for c in ("ax", "ay", "az") if man.has(c)]
    if not accels:
        return man
    x, y, z = (float(v) for v in position)
    p, q, r = man["p"], man["q"], man["r"]
    pd, qd, rd = (smooth_derivative(v, man.dt, window_s=window_s) for v in (p, q, r))
    c1, c2, c3 = q * z - r * y, r * x - p * z, p * y - q * x  # omega x r
    offset = {
        "ax": (qd * z - rd * y) + (q * c3 - r * c2),
        "ay": (rd * x - pd * z) + (r * c1 - p * c3),
        "az": (pd * y - qd * x) + (p * c2 - q * c1),
    }
    sig = dict(man.signals)
    for c in accels:
        sig[c] = sig[c] - offset[c]
    return replace(man, signals=sig)


def _load(
    catalog: Catalog,
    maneuver_id: int,
    needed: Sequence[str],
    use_compat: bool,
    optional: Sequence[str] = OPTIONAL,
):
    from ftdb.runs import apply_sensor_corrections, maneuver_data, sensor_corrections

    raw = maneuver_data(catalog, maneuver_id)
    units = raw.units
    chans = list(needed)
    if "alpha" in chans and "alpha" not in units and "alpha_vane" in units:
        chans[chans.index("alpha")] = "alpha_vane"
    if "beta" in chans and "beta" not in units and "beta_vane" in units:
        chans[chans.index("beta")] = "beta_vane"
    absent = [c for c in chans if c not in units]
    if absent:
        raise EstimationError(f"maneuver {maneuver_id} lacks channel(s) {', '.join(absent)}")
    extra = [c for c in dict.fromkeys(optional) if c in units and c not in chans]
    frame = raw.on_time_base(chans + extra)
    sig = {c.removesuffix("_vane"): frame[c].to_numpy(dtype=float) for c in chans + extra}
    corr = sensor_corrections(catalog, raw.record_id, maneuver_id) if use_compat else {}
    sig = apply_sensor_corrections(sig, corr)
    t = frame.index.to_numpy(dtype=float)
    # resample to a uniform time base (the estimators integrate at one data rate)
    tu = np.linspace(t[0], t[-1], t.size)
    if not np.allclose(tu, t, rtol=0, atol=1e-9):
        sig = {k: np.interp(tu, t, v) for k, v in sig.items()}
    return Maneuver(tu - tu[0], sig, f"maneuver {maneuver_id}"), raw, corr


OUTPUTS = {
    "short_period": ("alpha", "q", "az"),
    "lateral": ("beta", "p", "r", "phi", "ay"),
    "longitudinal": ("vtas", "alpha", "theta", "q", "ax", "az"),
}
CORE_OUTPUTS = {"short_period": 2, "lateral": 4, "longitudinal": 4}


def _outputs(catalog: Catalog, maneuver_id: int, model: str) -> tuple[str, ...]:
    """A built-in model's outputs: its state channels plus the accelerations the record has."""
    from ftdb.models import Channel
    from ftdb.models import Maneuver as ManeuverRow

    with catalog.session() as s:
        m = s.get(ManeuverRow, maneuver_id)
        if m is None:
            raise CatalogError(f"no maneuver {maneuver_id}")
        have = set(s.scalars(select(Channel.name).where(Channel.record_id == m.record_id)))
    have |= {c.removesuffix("_vane") for c in have}
    outs = OUTPUTS[model]
    core = CORE_OUTPUTS[model]
    return outs[:core] + tuple(o for o in outs[core:] if o in have)


def check_request(*, method: str | None = None, model: str | None = None) -> None:
    """Raise EstimationError unless ``method`` (when given) is one of ``METHODS`` and
    ``model`` (when given) a registered model."""
    if method is not None and method not in METHODS:
        raise EstimationError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    if model is not None and model not in available_models():
        raise EstimationError(
            f"model must be one of {', '.join(available_models())} (or register one with "
            f"analysis.estimation.register_model), not {model!r}"
        )


def _build_model(
    catalog: Catalog, first_id: int, model: str, outputs: Sequence[str] | None
) -> Model:
    """The registered model ``model``; built-in ones with ``outputs`` (default: states plus
    the recorded accelerations), user models with their own outputs unless given."""
    check_request(model=model)
    if model in OUTPUTS:
        outs = tuple(outputs) if outputs else _outputs(catalog, first_id, model)
        return get_model(model, outputs=outs)
    if not outputs:
        return get_model(model)
    try:
        return get_model(model, outputs=tuple(outputs))
    except TypeError:
        mdl = get_model(model)
        if tuple(outputs) != mdl.outputs:
            raise EstimationError(
                f"model {model!r} has fixed outputs {list(mdl.outputs)}; --outputs cannot "
                f"change them"
            ) from None
        return mdl


def _constants(
    infos: Sequence[AircraftInfo],
    mass_channel: np.ndarray | None,
    required: Sequence[str] = INERTIAL,
) -> AircraftConstants:
    """The constants of the estimate, from the first maneuver's aircraft and configuration
    (mass: the mean of the ``mass`` channel when every maneuver has one); raises when a
    maneuver's configuration lacks a ``required`` value."""
    need = [k for k in INERTIAL if k in required and not (k == "mass" and mass_channel is not None)]
    for i in infos:
        missing = i.lacking(need)
        if missing:
            raise EstimationError(
                f"{i.describe()} lacks {', '.join(missing)} (needed for the derivative estimate)"
            )
    info = infos[0]
    mass = float(np.mean(mass_channel)) if mass_channel is not None else info.mass
    have = {"mass": mass, "ix": info.ix, "iy": info.iy, "iz": info.iz}
    # constants the model does not use may be unknown: NaN, so any use of them shows
    vals = {k: (np.nan if v is None else float(v)) for k, v in have.items()}
    return AircraftConstants(
        s=info.s, b=info.b, cbar=info.cbar, mass=vals["mass"], ix=vals["ix"], iy=vals["iy"],
        iz=vals["iz"], ixz=info.ixz or 0.0, thrust_tilt=float(info.thrust.get("tilt", 0.0)),
    )  # fmt: skip


def _predicted_fixes(
    model: Model,
    names: Sequence[str],
    predicted: Mapping[str, Any],
    chosen: Sequence[str],
) -> dict[str, float]:
    """Values of ``names`` from the aircraft's ``predicted`` database for the terms of
    ``model`` that are not free and that the caller did not choose (``chosen``: the names
    given as absent or fixed)."""
    out: dict[str, float] = {}
    for n in names:
        if n not in model.parameter_names or n in chosen or model.parameter(n).status == "free":
            continue
        v = predicted.get(n)
        if isinstance(v, int | float) and np.isfinite(v):
            out[n] = float(v)
    return out


def with_maneuver_constants(model: Model, names: Sequence[str]) -> Model:
    """``model`` with the parameters ``names`` (constant terms of the state equations, e.g. Cl0
    and Cn0) estimated per maneuver.

    Each becomes an extra state with zero derivative (state augmentation), so the output-error
    estimator fits its value per maneuver as one more initial state (``x0[Cl0]@maneuver``);
    the shared parameters become absent. Start value: the maneuver's channel of that name, if
    any, else 0. The named parameters must enter the state equations only: the output
    equations see them only through the state derivatives.
    """
    names = tuple(names)
    for n in names:
        model.parameter(n)  # raises for unknown names
    if not names:
        return model
    nx = len(model.states)
    base_f, base_h, transform = model.state_fn, model.output_fn, model.param_transform

    def _sub(x: np.ndarray, p: Mapping[str, Any]) -> dict[str, Any]:
        p2 = dict(p)
        for j, n in enumerate(names):
            v = x[..., nx + j]
            # constant in time: over a whole history (nb, N) one value per batch row (nb, 1)
            p2[n] = v[..., :1] if v.ndim >= 2 else v
        return dict(transform(p2)) if transform is not None else p2

    def f(x, u, p, c):
        xd = base_f(x[..., :nx], u, _sub(x, p), c)
        out = np.zeros(xd.shape[:-1] + (nx + len(names),))
        out[..., :nx] = xd
        return out

    def h(x, xdot, u, p, c):
        return base_h(x[..., :nx], xdot[..., :nx], u, _sub(x, p), c)

    base = model.with_parameters(absent=names)
    return replace(
        base,
        states=(*model.states, *names),
        state_channels=(*model.state_channels, *names),
        state_fn=f,
        output_fn=h,
        param_transform=None,
        description=f"{model.description}; {', '.join(names)} per maneuver",
    )


def _has_modes(model: Model) -> bool:
    """Whether ``analysis.modal`` can rate the model: lateral states, or longitudinal states
    with the nondimensional CLa (for n/alpha)."""
    states, names = set(model.states), set(model.parameter_names)
    return {"beta", "p", "r", "phi"} <= states or ({"alpha", "q"} <= states and "CLa" in names)


def _modes(model, estimates, consts, man: Maneuver, hq_class: str, category: str) -> dict:
    from analysis.modal import modes_from_estimates

    if not _has_modes(model):
        return {}
    inputs = {k: float(np.mean(man[k][: max(5, man.n // 20)])) for k in model.inputs}
    for k in model.optional_inputs:
        if man.has(k):
            inputs[k] = float(np.mean(man[k][: max(5, man.n // 20)]))
    x_trim = {s: float(man[c][0]) for s, c in zip(model.states, model.state_channels, strict=True)
              if man.has(c)}  # fmt: skip
    try:
        m = modes_from_estimates(
            model, estimates, consts, inputs=inputs, x_trim=x_trim, hq_class=hq_class,
            category=category,
        )  # fmt: skip
    except (EstimationError, KeyError) as exc:
        return {"error": str(exc)}

    def mode(md) -> dict[str, float]:
        return {
            "omega_n": md.omega_n, "zeta": md.zeta, "time_constant": md.time_constant,
            "period": md.period, "time_to_half": md.time_to_half,
            "time_to_double": md.time_to_double,
        }  # fmt: skip

    out: dict[str, Any] = {"levels": dict(m.levels), "hq_class": hq_class, "category": category}
    if hasattr(m, "short_period"):
        out["short_period"] = mode(m.short_period)
        out["cap"], out["n_alpha"] = m.cap, m.n_alpha
        if m.phugoid is not None:
            out["phugoid"] = mode(m.phugoid)
    else:
        out.update(dutch_roll=mode(m.dutch_roll), roll=mode(m.roll), spiral=mode(m.spiral))
    return {k: finite(v) for k, v in out.items()}


# -- time histories in the store ----------------------------------------------------------
@dataclass(frozen=True)
class Series:
    """Measured ``z`` and model ``y`` (N, ny) of one maneuver's outputs (or, for equation
    error, of its coefficient equations) on time ``t`` [s since the maneuver start]."""

    maneuver_id: int
    names: tuple[str, ...]
    t: np.ndarray
    z: np.ndarray
    y: np.ndarray
    validation: bool = False


def write_series(catalog: Catalog, series: Sequence[Series], units: Mapping[str, str]) -> str:
    """Write one Parquet store file for a run and return its key.

    Rows are the samples of every maneuver, one after the other; columns: ``time`` (the
    store's int64 ns, time since the maneuver start), ``maneuver_id``, ``validation`` (1 for
    a held-out maneuver predicted with the estimates, else 0), and per output ``X``
    (measured), ``X_model`` and ``X_residual`` = measured - model (NaN where a maneuver has
    no such output). Units (SI) in the field metadata.
    """
    from ftdb.store import ChannelMeta, make_table, seconds_to_ns

    names = list(dict.fromkeys(n for s in series for n in s.names))
    n_all = sum(s.t.size for s in series)
    cols: dict[str, np.ndarray] = {
        "maneuver_id": np.concatenate([np.full(s.t.size, float(s.maneuver_id)) for s in series]),
        "validation": np.concatenate([np.full(s.t.size, float(s.validation)) for s in series]),
    }
    for n in names:
        for suffix in ("", "_model", "_residual"):
            cols[n + suffix] = np.full(n_all, np.nan)
    start = 0
    for s in series:
        sl = slice(start, start + s.t.size)
        for j, n in enumerate(s.names):
            cols[n][sl] = s.z[:, j]
            cols[n + "_model"][sl] = s.y[:, j]
            cols[n + "_residual"][sl] = s.z[:, j] - s.y[:, j]
        start += s.t.size
    meta = {k: ChannelMeta(unit=units.get(k.removesuffix("_model").removesuffix("_residual"),
                                          ""))
            for k in cols}  # fmt: skip
    meta["maneuver_id"] = meta["validation"] = ChannelMeta(unit="1")
    t = np.concatenate([s.t for s in series])
    return catalog.store.write(make_table(seconds_to_ns(t), cols, meta)).path


def _output_units(model: Model) -> dict[str, str]:
    from ftdb.vocab import CHANNELS_BY_NAME

    out = {}
    for j, name in enumerate(model.outputs):
        if model.output_units:
            out[name] = model.output_units[j]
        elif name in CHANNELS_BY_NAME:
            out[name] = CHANNELS_BY_NAME[name].unit
    for r in model.regressions:
        out[r.name] = r.unit
    return out


def _quality(names: Sequence[str], q) -> dict[str, dict[str, float]]:
    return {
        "tic": dict(zip(names, np.asarray(q.tic, float).tolist(), strict=True)),
        "r_squared": dict(zip(names, np.asarray(q.r_squared, float).tolist(), strict=True)),
    }


def _split(values: np.ndarray, mans: Sequence[Maneuver]) -> list[np.ndarray] | None:
    sizes = [m.n for m in mans]
    if sum(sizes) != values.size:
        return None
    return np.split(values, np.cumsum(sizes)[:-1])


def _regression_series(ids, mans, regs: Mapping[str, Any]) -> list[Series]:
    """Per maneuver: measured coefficient (fitted + residual) and the fit, per equation."""
    out = []
    names = tuple(regs)
    parts = {k: (_split(r.fitted, mans), _split(r.residuals, mans)) for k, r in regs.items()}
    if not names or any(f is None or v is None for f, v in parts.values()):
        return out
    for i, (mid, man) in enumerate(zip(ids, mans, strict=True)):
        y = np.column_stack([parts[k][0][i] for k in names])
        z = y + np.column_stack([parts[k][1][i] for k in names])
        out.append(Series(mid, names, man.t, z, y))
    return out


# -- the estimators ------------------------------------------------------------------------
@dataclass
class _Estimate:
    est: dict[str, float]
    sd: dict[str, float]
    fit: dict[str, Any]
    result: dict[str, Any]
    series: list[Series]
    excluded: tuple[str, ...] = ()


def _correlation_blocks(regs: Mapping[str, Any]) -> dict[str, Any]:
    """Block-diagonal correlation of independently fitted equations."""
    names = [n for r in regs.values() for n in r.names]
    m = np.zeros((len(names), len(names)))
    k = 0
    for r in regs.values():
        p = len(r.names)
        m[k : k + p, k : k + p] = r.correlation()
        k += p
    return {"names": names, "matrix": m.tolist()}


def _stepwise(mdl: Model, mans: Sequence[Maneuver], consts, f_in: float, f_out: float):
    """Stepwise regression of each of the model's equations (partial-F entry and exit, PSE);
    the equation's constant term is the always-included bias."""
    from analysis.estimation.equation_error import regression_data
    from analysis.estimation.simulation import constants_dict
    from analysis.estimation.stepwise import stepwise_regression

    if not mdl.regressions:
        raise EstimationError(f"model {mdl.name!r} defines no equation-error form for swr")
    c = constants_dict(consts)
    regs, info, skipped, excluded = {}, {}, {}, []
    for reg in mdl.regressions:
        try:
            z, cols, seg = regression_data(mdl, mans, c, reg.name)
        except EstimationError as exc:
            skipped[reg.name] = str(exc)
            continue
        const = [k for k, v in cols.items() if np.ptp(v) == 0 and v.size and v[0] != 0]
        bias = const[0] if const else f"{reg.name}_bias"
        cand = {k: v for k, v in cols.items() if k != bias}
        res = stepwise_regression(z, cand, bias_name=bias, f_in=f_in, f_out=f_out, segments=seg)
        regs[reg.name] = res.fit
        excluded += [k for k in cand if k not in res.selected]
        info[reg.name] = {
            "selected": list(res.selected),
            "excluded": [k for k in cand if k not in res.selected],
            "bias": bias,
            "pse": res.pse,
            "r_squared": res.fit.r_squared,
            "f": res.fit.f_statistic,
            "history": [
                {
                    "action": h.action,
                    "term": h.term,
                    "partial_f": h.partial_f,
                    "r_squared": h.r_squared,
                    "pse": h.pse,
                }
                for h in res.history
            ],  # fmt: skip
        }
    if not regs:
        raise EstimationError(f"stepwise regression: no equation could be fitted ({skipped})")
    return regs, info, skipped, tuple(excluded)


def _start(base: Model, names: Sequence[str], mans, consts) -> dict[str, float] | None:
    """Equation-error start values with ``names`` as shared constant terms (the per-maneuver
    model has none in its equation-error form); None when equation error cannot run."""
    from analysis.estimation.equation_error import equation_error

    if not names or not base.regressions:
        return None
    try:
        ee = equation_error(base.with_parameters(free=names), mans, consts, skip_missing=True)
    except EstimationError:
        return None
    return {k: v for k, v in ee.estimates.items() if k in base.free and k not in names}


def _estimate(method, mdl, mans, consts, ids, biases, f_in, f_out, start=None) -> _Estimate:
    from analysis.estimation.equation_error import equation_error
    from analysis.estimation.filter_error import filter_error
    from analysis.estimation.fit_quality import predict
    from analysis.estimation.output_error import output_error
    from analysis.estimation.stabilized import stabilized_output_error

    if method in ("ee", "swr"):
        if method == "ee":
            ee = equation_error(mdl, mans, consts, skip_missing=True)
            regs, skipped, excluded = ee.regressions, ee.skipped, ()
            result: dict[str, Any] = {"skipped": skipped}
        else:
            regs, info, skipped, excluded = _stepwise(mdl, mans, consts, f_in, f_out)
            result = {"skipped": skipped, "stepwise": info}
        est = {k: v for r in regs.values() for k, v in r.as_dict().items()
               if k in mdl.parameter_names}  # fmt: skip
        sd = {k: v for r in regs.values() for k, v in r.std_dict().items() if k in est}
        fit: dict[str, Any] = {
            name: {"r_squared": {name: r.r_squared}, "f": {name: r.f_statistic}}
            for name, r in regs.items()
        }
        if method == "swr":
            for name in regs:
                fit[name]["pse"] = {name: result["stepwise"][name]["pse"]}
        result["correlation"] = _correlation_blocks(regs)
        return _Estimate(est, sd, fit, result, _regression_series(ids, mans, regs), excluded)
    if method == "oe":
        res = output_error(mdl, mans, consts, bias_free=biases, start=start)
    elif method == "soe":
        res = stabilized_output_error(mdl, mans, consts, bias_free=biases)
    else:
        res = filter_error(mdl, mans, consts, bias_free=biases)
    est = {k: res.estimates[k] for k in res.names}
    sd = dict(res.std_errors)
    result = {"correlation": {"names": list(res.names), "matrix": res.correlation.tolist()}}
    outs = tuple(mdl.outputs)
    if method == "fem":
        fit = {f"maneuver {i}": _quality(outs, q) for i, q in zip(ids, res.quality, strict=True)}
        result.update(process_noise=res.process_noise, iterations=res.iterations)
        # the filter's innovations are not a model time history: the stored model output is
        # the deterministic simulation with the estimates (x0 and biases fitted)
        full = mdl.values() | est
        series = []
        for i, man in zip(ids, mans, strict=True):
            p = predict(mdl, full, man, consts, bias_free=biases or False)
            series.append(Series(i, outs, p.t, p.z, p.y))
    else:
        fit = {f"maneuver {i}": _quality(outs, m.quality)
               for i, m in zip(ids, res.maneuvers, strict=True)}  # fmt: skip
        result.update(iterations=res.iterations, cost=res.cost, start_method=res.start_method)
        series = [Series(i, outs, m.t, m.z, m.y) for i, m in zip(ids, res.maneuvers, strict=True)]
        extra = [s for s in mdl.states if s in mdl.parameter_names]  # per-maneuver constants
        if extra:
            result["maneuver_constants"] = {
                str(i): {**{k: m.x0[k] for k in extra},
                         **{f"{k}_std": m.x0_std.get(k, float("nan")) for k in extra}}
                for i, m in zip(ids, res.maneuvers, strict=True)
            }  # fmt: skip
    return _Estimate(est, sd, fit, result, series)


def _validate(mdl, full, consts, val_loaded, biases) -> tuple[dict, list[Series]]:
    """Predict held-out maneuvers with the estimates (their x0 and biases fitted)."""
    from analysis.estimation.fit_quality import predict

    quality, series = {}, []
    outs = tuple(mdl.outputs)
    for mid, man in val_loaded:
        p = predict(mdl, full, man, consts, bias_free=tuple(biases) or False)
        quality[f"maneuver {mid}"] = _quality(outs, p.quality)
        series.append(Series(mid, outs, p.t, p.z, p.y, validation=True))
    return quality, series


def run_derivatives(
    catalog: Catalog,
    maneuvers: str | Sequence[int],
    *,
    model: str = "short_period",
    method: str = "oe",
    bias_free: Sequence[str] | None = None,
    absent: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    use_compatibility: bool = True,
    category: str | None = None,
    outputs: Sequence[str] | None = None,
    validate: str | Sequence[int] | None = None,
    store_series: bool = True,
    f_in: float = 4.0,
    f_out: float = 4.0,
    moment_biases: Sequence[str] | None = None,
    accel_position: Sequence[float] | None = None,
    predicted_fixed: Sequence[str] | None = None,
    tags: Mapping[str, Any] | None = None,
) -> DerivativesJobResult:
    """Estimate ``model``'s derivatives from ``maneuvers`` (ids or a query string, see
    ``analysis.jobs.lookup.parse_maneuver_spec``) by ``method`` (oe, ee, swr, fem, soe) and
    record the run.

    ``model`` is any registered model; ``outputs`` chooses a built-in model's outputs.
    ``use_compatibility`` applies each maneuver's compatibility corrections (recorded in the
    run's parameters). ``validate`` (ids or a query) names held-out maneuvers predicted with
    the estimates; their TIC and R^2 go into the run. ``swr`` selects each equation's terms
    by stepwise regression (``f_in``, ``f_out``). ``moment_biases`` names constant terms
    (default for oe: Cl0 and Cn0 of the lateral model) estimated per maneuver, like the
    initial states and output biases (``with_maneuver_constants``); they absorb
    control-position sensor biases and trim differences between maneuvers; ``()`` turns
    them off (then those terms are shared, unless ``absent``). Their values are in
    ``maneuver_constants``. The accelerometers are moved to the CG
    (``accelerations_at_cg``) from ``accel_position`` [m, body axes from the CG], by
    default the aircraft definition's ``[sensor_positions] accelerometer``; ``(0, 0, 0)``
    uses them as recorded. ``predicted_fixed`` names terms fixed at the aircraft's predicted
    value (``[predicted]``) when the caller neither frees, fixes nor removes them (default
    ``PREDICTED_FIXED``: Cmadot of the short-period and longitudinal models, which the data
    cannot separate from Cmq and which, left out, shifts Cma; ``()``: none); the values used
    are in the run parameters (``predicted_fixed``). With ``store_series`` the measured and
    model time histories and residuals are written to one store file (``store_path``).
    ``tags`` are extra entries for the run's parameters (the batch job writes its id there).
    A bad request (unknown method or model, missing channels or inertias) raises before a run
    starts; the run is stored as failed, with the error, when the estimator raises.
    """
    from ftdb.runs import RunRecorder

    check_request(method=method)
    ids = resolve_maneuvers(catalog, maneuvers)
    val_ids = [] if validate is None else resolve_maneuvers(catalog, validate)
    both = sorted(set(ids) & set(val_ids))
    if both:
        raise EstimationError(f"maneuver(s) {both} cannot be both estimated and validated")
    mdl = _build_model(catalog, ids[0], model, outputs)
    regression = method in ("ee", "swr")
    if absent is not None:
        ab = tuple(absent)
    else:
        ab = (DEFAULT_ABSENT_REGRESSION if regression else DEFAULT_ABSENT).get(model, ())
    if ab:
        mdl = mdl.with_parameters(absent=ab)
    if fixed:
        mdl = mdl.with_parameters(fixed=dict(fixed))
    if moment_biases is None:
        mb = MOMENT_BIASES.get(model, ()) if method == "oe" else ()
        mb = tuple(n for n in mb if n in mdl.free)
    else:
        mb = tuple(moment_biases)
        if mb and method != "oe":
            raise EstimationError(f"moment biases per maneuver need method oe, not {method!r}")
        not_free = [n for n in mb if mdl.parameter(n).status != "free"]
        if not_free:
            raise EstimationError(f"moment biases {not_free} are fixed or absent in the model")
    base_mdl = mdl
    mdl = with_maneuver_constants(base_mdl, mb)
    biases = DEFAULT_BIASES.get(model, ()) if bias_free is None else tuple(bias_free)
    biases = tuple(b for b in biases if b in mdl.outputs)
    needed = list(dict.fromkeys([*mdl.inputs, *mdl.outputs, *base_mdl.state_channels]))
    optional = [*OPTIONAL, *mdl.optional_inputs]
    loaded = [_load(catalog, i, needed, use_compatibility, optional) for i in ids]
    val = [_load(catalog, i, needed, use_compatibility, optional) for i in val_ids]
    raws = [x[1] for x in loaded]
    infos = [maneuver_aircraft(catalog, r.maneuver_id, r.info.get("aircraft_id"),
                               r.info.get("configuration_id"), job="estimator")
             for r in raws + [x[1] for x in val]]  # fmt: skip
    if len({i.name for i in infos}) > 1:
        raise EstimationError("maneuvers of different aircraft cannot share one estimate")
    info = infos[0]
    pf_names = PREDICTED_FIXED.get(model, ()) if predicted_fixed is None else predicted_fixed
    chosen = [*(absent or ()), *(fixed or {})]
    pf = _predicted_fixes(base_mdl, pf_names, info.predicted, chosen)
    if pf:
        base_mdl = base_mdl.with_parameters(fixed=pf)
        mdl = with_maneuver_constants(base_mdl, mb)
    if accel_position is not None:
        acc_pos = tuple(float(v) for v in accel_position)
        if len(acc_pos) != 3:
            raise EstimationError(f"accel_position must be (x, y, z) in m, not {accel_position}")
    else:
        acc_pos = _definition_position(info.definition)
    mans = [accelerations_at_cg(x[0], acc_pos) for x in loaded]
    val = [(accelerations_at_cg(x[0], acc_pos), *x[1:]) for x in val]
    mass = np.concatenate([m["mass"] for m in mans]) if all(m.has("mass") for m in mans) else None
    required = INERTIAL if model in BUILTIN_MODELS else tuple(mdl.constants)
    consts = _constants(infos, mass, required)
    params = {
        "maneuvers": ids,
        "model": model,
        "outputs": list(mdl.outputs),
        "bias_free": list(biases),
        "absent": list(ab),
        "fixed": dict(fixed or {}),
        "predicted_fixed": pf,
        "moment_biases": list(mb),
        "accel_position": None if acc_pos is None else list(acc_pos),
        "configurations": sorted({str(i.configuration) for i in infos}),
        "corrected": bool(use_compatibility),
        "corrections": loaded[0][2],
        "corrections_by_maneuver": {str(i): x[2] for i, x in zip(ids, loaded, strict=True)},
        "validation": [
            {"maneuver_id": x[1].maneuver_id, "data_hash": x[1].data_hash, "corrections": x[2]}
            for x in val
        ],  # fmt: skip
    }
    if method == "swr":
        params.update(f_in=f_in, f_out=f_out)
    params.update(tags or {})
    run = RunRecorder(
        catalog, kind="derivatives", method=method, model=model, parameters=params, inputs=raws
    )
    try:
        with run:
            start = _start(base_mdl, mb, mans, consts) if method == "oe" else None
            e = _estimate(method, mdl, mans, consts, ids, biases, f_in, f_out, start)
            full = mdl.values()
            full.update({k: 0.0 for k in e.excluded if k in full})
            full.update(e.est)
            validation, val_series = {}, []
            # modes of the shared model (the per-maneuver constants do not change them)
            mdl_modes = base_mdl.with_parameters(absent=mb) if mb else base_mdl
            if val:
                validation, val_series = _validate(
                    mdl,
                    full,
                    consts,
                    [(i, x[0]) for i, x in zip(val_ids, val, strict=True)],
                    biases,
                )
            modes = _modes(mdl_modes, full, consts, mans[0], info.hq_class,
                           category or FLIGHT_PHASE.get(model, "A"))  # fmt: skip
            for k, v in e.est.items():
                run.add_estimate(k, v, e.sd.get(k), mdl.parameter(k).unit)
            # derivatives the data barely determine (1-sigma above half the estimate): flagged
            e.result["poorly_identified"] = [
                k for k, v in e.est.items() if k in e.sd and v != 0 and e.sd[k] > 0.5 * abs(v)
            ]
            series = e.series + val_series
            if store_series and series:
                run.store_path = write_series(catalog, series, _output_units(mdl))
            run.result = finite({**e.result, "fit": e.fit, "modes": modes,
                                  "validation": validation})  # fmt: skip
    except Exception as exc:
        # the run is stored as failed; let callers (the batch) know which run holds the error
        if run.run_id is not None:
            with contextlib.suppress(AttributeError):
                exc.ftdb_run_id = run.run_id  # type: ignore[attr-defined]
        raise
    assert run.run_id is not None
    return DerivativesJobResult(
        run_id=run.run_id, method=method, model=model, estimates=dict(e.est),
        std_errors=dict(e.sd), fit=finite(e.fit), modes=modes, maneuver_ids=tuple(ids),
        poorly_identified=tuple(e.result["poorly_identified"]),
        validation=finite(validation), stepwise=finite(e.result.get("stepwise", {})),
        store_path=run.store_path,
        maneuver_constants=finite(e.result.get("maneuver_constants", {})),
    )  # fmt: skip


DEMO_TYPES = {"short_period": ("short_period",),
              "lateral": ("dutch_roll", "aileron_roll", "rudder_input")}  # fmt: skip


def _demo_method(ids: Sequence[int], flags: Sequence[Any], quick: bool) -> tuple[str, str]:
    """Method and reason for a demo run: filter error when segmentation flagged turbulence on
    any of its maneuvers (output error is biased by the turbulence response), else output
    error; ``quick`` keeps output error (filter error costs tens of seconds per run)."""
    rough = [i for i, f in zip(ids, flags, strict=True) if "turbulence" in list(f or ())]
    if not rough:
        return "oe", "no turbulence flag on the maneuvers: output error"
    which = ", ".join(map(str, rough))
    if quick:
        return "oe", (f"turbulence flagged on maneuver(s) {which}; quick demo: output error "
                      f"(biased by turbulence; the full demo uses filter error)")  # fmt: skip
    return "fem", f"turbulence flagged on maneuver(s) {which}: filter error"


def demo_runs(catalog: Catalog, *, quick: bool = False) -> list[dict[str, Any]]:
    """Derivatives of the demo catalog: per aircraft and configuration, one run per model over
    its short-period (and lateral) maneuvers (at most 2 maneuvers when ``quick``), by output
    error, or by filter error where segmentation flagged turbulence (not when ``quick``);
    the summary says which and why (``method_reason``). A failed run is stored as failed; its
    error is in the returned summary."""
    from ftdb.query import ManeuverFilter, query_maneuvers

    out: list[dict[str, Any]] = []
    for model, types in DEMO_TYPES.items():
        df = query_maneuvers(catalog, ManeuverFilter(type=list(types)), with_runs=False)
        if df.empty:
            continue
        for (aircraft, config), group in df.groupby(["aircraft", "configuration"], dropna=False):
            group = group.iloc[: 2 if quick else 6]
            ids = [int(i) for i in group["id"]]
            method, reason = _demo_method(ids, list(group["quality_flags"]), quick)
            summary: dict[str, Any] = {
                "kind": "derivatives", "method": method, "method_reason": reason,
                "model": model, "aircraft": aircraft, "configuration": config, "maneuvers": ids,
            }  # fmt: skip
            try:
                res = run_derivatives(catalog, ids, model=model, method=method)
            except (EstimationError, CatalogError) as exc:
                summary.update(status="failed", error=str(exc))
            else:
                summary.update(status="done", run_id=res.run_id, estimates=res.estimates,
                               levels=res.modes.get("levels"),
                               poorly_identified=list(res.poorly_identified))  # fmt: skip
            out.append(summary)
    return out
