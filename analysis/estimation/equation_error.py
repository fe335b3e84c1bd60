"""Equation-error estimation of a model's parameters (Klein & Morelli 2006, ch. 5).

Each of the model's ``Regression`` equations (e.g. CL, Cm from measured accelerations and
smoothed angular accelerations, docs/domain.md section 5) is fitted by least squares over all
maneuvers together; fixed parameters move to the measured side, absent ones are dropped.
Standard errors are corrected for coloured residuals (``analysis.estimation.regression``);
fixed parameters given with a 1-sigma (``consider``, e.g. predicted terms) add S Pc S',
S = -(X'X)^-1 X'Xc, to them (``analysis.estimation.consider``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from analysis.estimation.consider import check_consider, merge_summaries
from analysis.estimation.data import AircraftConstants, Maneuver
from analysis.estimation.errors import EstimationError
from analysis.estimation.models.base import Model
from analysis.estimation.regression import FixedTerm, RegressionResult, least_squares
from analysis.estimation.simulation import constants_dict, prepare


@dataclass(frozen=True)
class EquationErrorResult:
    """Estimates and standard errors of every fitted parameter, plus each equation's fit.

    ``std_errors`` are the reported ones: coloured-residual corrected (``colored=True``, the
    default) or plain; ``std_errors_plain`` are always the white-residual bounds
    s^2 (X'X)^-1 and ``std_errors_corrected`` the corrected ones ({} with ``colored=False``).
    With fixed terms considered, all three include their share S Pc S';
    ``std_errors_noise_only`` are the reported ones without it and ``consider`` the terms
    (value, sigma, sensitivity of each free parameter of the equations they enter).
    """

    model_name: str
    estimates: dict[str, float]
    std_errors: dict[str, float]
    regressions: dict[str, RegressionResult]
    skipped: dict[str, str]
    std_errors_plain: dict[str, float] = field(default_factory=dict)
    std_errors_corrected: dict[str, float] = field(default_factory=dict)
    std_errors_noise_only: dict[str, float] = field(default_factory=dict)
    consider: dict[str, dict[str, object]] = field(default_factory=dict)


def regression_data(
    model: Model,
    maneuvers: Sequence[Maneuver],
    c: Mapping[str, float],
    name: str,
    *,
    smoothing_window_s: float = 0.2,
    constant_inputs: Sequence[str] = (),
) -> tuple[np.ndarray, dict[str, np.ndarray], list[int]]:
    """Measured target and candidate regressors (all non-absent terms) of one equation, stacked
    over ``maneuvers``; fixed terms are subtracted from the target."""
    z, cols, _, seg = regression_columns(model, maneuvers, c, name,
                                         smoothing_window_s=smoothing_window_s,
                                         constant_inputs=constant_inputs)  # fmt: skip
    return z, cols, seg


def regression_columns(
    model: Model,
    maneuvers: Sequence[Maneuver],
    c: Mapping[str, float],
    name: str,
    *,
    smoothing_window_s: float = 0.2,
    constant_inputs: Sequence[str] = (),
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray], list[int]]:
    """``regression_data`` with the fixed terms' regressors: (target with value x regressor of
    each fixed term subtracted, free regressors, fixed regressors, samples per maneuver)."""
    reg = next((r for r in model.regressions if r.name == name), None)
    if reg is None:
        raise EstimationError(f"model {model.name!r} has no equation {name!r}")
    zs, cols, fixed, seg = [], {}, {}, []
    for m in maneuvers:
        prep = prepare(
            model,
            m,
            constant_inputs=constant_inputs,
            smoothing_window_s=smoothing_window_s,
            need_outputs=False,
        )
        z = np.array(reg.target(prep.view, c), dtype=float)
        for pname, fn in reg.regressors.items():
            par = model.parameter(pname)
            if par.status == "absent":
                continue
            xr = np.broadcast_to(np.asarray(fn(prep.view, c), float), z.shape)
            if par.status == "fixed":
                z = z - par.value * xr
                fixed.setdefault(pname, []).append(xr)
            else:
                cols.setdefault(pname, []).append(xr)
        zs.append(z)
        seg.append(z.size)
    stack = {k: np.concatenate(v) for k, v in cols.items()}
    return np.concatenate(zs), stack, {k: np.concatenate(v) for k, v in fixed.items()}, seg


def fixed_terms(
    model: Model, fixed: Mapping[str, np.ndarray], sigma: Mapping[str, float]
) -> dict[str, FixedTerm]:
    """The ``FixedTerm`` of each fixed regressor ``fixed`` (name -> column) with a 1-sigma
    in ``sigma`` (checked consider terms)."""
    return {k: FixedTerm(x, model.parameter(k).value, sigma[k])
            for k, x in fixed.items() if k in sigma}  # fmt: skip


def equation_error(
    model: Model,
    maneuvers: Maneuver | Sequence[Maneuver],
    aircraft: AircraftConstants | Mapping[str, float] | None = None,
    *,
    equations: Sequence[str] | None = None,
    colored: bool = True,
    max_lag: int | None = None,
    smoothing_window_s: float = 0.2,
    constant_inputs: Sequence[str] = (),
    skip_missing: bool = False,
    consider: Mapping[str, float] | None = None,
) -> EquationErrorResult:
    """Fit the model's equations by least squares.

    ``equations`` selects by name (default all). With ``skip_missing`` an equation whose
    channels are missing is skipped (reason in ``skipped``) instead of raising.
    ``consider`` maps fixed parameters to the 1-sigma of their fixed values (a prediction's
    uncertainty); it is carried into the standard errors (exact for least squares).
    """
    mans = [maneuvers] if isinstance(maneuvers, Maneuver) else list(maneuvers)
    if not mans:
        raise EstimationError("equation_error: no maneuvers given")
    if not model.regressions:
        raise EstimationError(f"model {model.name!r} defines no equation-error form")
    c = constants_dict(aircraft)
    model.check_constants(c)
    cons_sigma = check_consider(model, consider or {})
    names = [r.name for r in model.regressions] if equations is None else list(equations)
    est: dict[str, float] = {}
    std: dict[str, float] = {}
    plain: dict[str, float] = {}
    noise: dict[str, float] = {}
    parts: list[dict[str, dict[str, object]]] = []
    regs: dict[str, RegressionResult] = {}
    skipped: dict[str, str] = {}
    for name in names:
        try:
            z, cols, fixed, seg = regression_columns(
                model,
                mans,
                c,
                name,
                smoothing_window_s=smoothing_window_s,
                constant_inputs=constant_inputs,
            )
        except EstimationError as exc:
            if skip_missing:
                skipped[name] = str(exc)
                continue
            raise
        if not cols:
            skipped[name] = "no free parameters"
            continue
        res = least_squares(z, cols, colored=colored, max_lag=max_lag, segments=seg,
                            consider=fixed_terms(model, fixed, cons_sigma))  # fmt: skip
        regs[name] = res
        est.update(res.as_dict())
        std.update(res.std_dict())
        plain.update(res.std_dict_plain())
        noise.update(res.std_dict_noise_only())
        if res.consider is not None:
            parts.append(res.consider.summary(res.names))
    corrected = dict(std) if colored else {}
    values = {k: model.parameter(k).value for k in cons_sigma}
    summary = merge_summaries(parts, values, cons_sigma) if cons_sigma else {}
    return EquationErrorResult(model.name, est, std, regs, skipped, plain, corrected,
                               noise if cons_sigma else {}, summary)  # fmt: skip
