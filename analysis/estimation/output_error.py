"""Output-error (maximum-likelihood) estimation with Cramer-Rao bounds.

Cost (Jategaonkar 2015, ch. 4; Klein & Morelli 2006, ch. 6), with R the measurement-noise
covariance:   J = 1/2 sum_k v_k' R^-1 v_k,   v_k = z_k - y_k(theta).
Each iteration: (1) output sensitivities S = dy/dtheta by central differences, all
perturbations integrated together in one vectorised batch (one pass over the data per
maneuver per iteration); output-bias sensitivities are exact (identity). (2) A Gauss-Newton
step  (M + lambda diag M) dtheta = g,  M = sum S' R^-1 S,  g = sum S' R^-1 v,  with
Levenberg-Marquardt damping lambda (0 while Gauss-Newton steps reduce J, raised x10 when a
step fails, lowered x10 after a success); the step is projected onto the parameter bounds.
(3) R re-estimated as the (diagonal, or full) sample covariance of the residuals.

Convergence (documented criteria): stop when the relative change of det(R) between iterations
is below ``tol_cost`` while every parameter moved by less than ``tol_sd`` of its current
Cramer-Rao standard error, or when the largest parameter change relative to max(|theta|, 0.01)
is below ``tol_param``; raise EstimationError after ``max_iter`` iterations, when no damped step
reduces J from the start values, or when the simulation diverges.

Cramer-Rao bounds: Cov(theta) ~ M^-1 at the optimum with the final R; standard errors are the
square roots of its diagonal; the correlation matrix (of M^-1, what the data separate) is
reported for every estimate. Fixed parameters given with an uncertainty (``consider``) add
S Pc S' to the covariance (``analysis.estimation.consider``), corrections of the data known
to their 1-sigma (``data_terms``: the sensor calibration) their shifts' outer products
(``analysis.estimation.data_consider``). Beside them (``std_errors_corrected``) the bounds
corrected for coloured residuals (``analysis.estimation.colored``: a vector autoregression of
the residuals at all lags, corrected for the fit), from the same final sensitivities.
Initial states and output biases are nuisance parameters per maneuver; several maneuvers share
the model parameters and R. Integration: RK4 at the data rate with the inputs at the step
midpoints linearly interpolated between the samples (``interpolation="linear"``, default),
by a 4-point cubic (``"cubic"``: for smooth, low-noise inputs) or held (``"hold"``); see
``analysis.estimation.simulation``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from analysis.estimation.colored import corrected_covariance, std_from
from analysis.estimation.consider import check_consider, consider_covariance
from analysis.estimation.data import AircraftConstants, Maneuver
from analysis.estimation.data_consider import DataTerm, data_consider
from analysis.estimation.errors import EstimationError
from analysis.estimation.fit_quality import FitQuality, fit_quality
from analysis.estimation.models.base import Model
from analysis.estimation.oe_problem import (
    _bounded_step,
    _cost,
    _estimate_r,
    _Problem,
    singular_check,
)
from analysis.estimation.simulation import Prepared, constants_dict, prepare

__all__ = [
    "Iteration",
    "ManeuverFit",
    "OutputErrorResult",
    "output_error",
    "singular_check",
    "start_values",
]


@dataclass(frozen=True)
class Iteration:
    """One accepted iteration: weighted cost, det(R), max relative undamped Gauss-Newton step,
    damping after the step, fraction of the step taken (1, or halved)."""

    cost: float
    det_r: float
    max_rel_step: float
    lm_lambda: float
    step_fraction: float = 1.0


@dataclass(frozen=True)
class ManeuverFit:
    """Per-maneuver nuisance estimates, time histories and fit quality."""

    name: str
    x0: dict[str, float]
    x0_std: dict[str, float]
    bias: dict[str, float]
    bias_std: dict[str, float]
    t: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    quality: FitQuality = field(repr=False)


@dataclass(frozen=True)
class OutputErrorResult:
    """Estimates with Cramer-Rao standard errors (``std_errors``, the plain bounds) and the
    coloured-residual corrected ones (``std_errors_corrected``; ``correction_lag``: the order
    of the residual autoregression, 0 for white residuals), correlation, R and per-maneuver
    fits. ``det_r`` is det(R) at the estimate, ``start_det_r`` at the start values and
    ``reference_det_r`` at the equation-error start when the fit started elsewhere (NaN when
    not computed)."""

    model_name: str
    method: str
    names: tuple[str, ...]
    estimates: dict[str, float]
    std_errors: dict[str, float]
    covariance: np.ndarray = field(repr=False)
    correlation: np.ndarray = field(repr=False)
    outputs: tuple[str, ...] = ()
    r: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    cost: float = 0.0
    iterations: int = 0
    converged: bool = False
    history: tuple[Iteration, ...] = field(default=(), repr=False)
    maneuvers: tuple[ManeuverFit, ...] = field(default=(), repr=False)
    at_bounds: tuple[str, ...] = ()
    start: dict[str, float] = field(default_factory=dict)
    start_method: str = ""
    wall_time_s: float = 0.0
    extra: dict[str, object] = field(default_factory=dict, repr=False)
    std_errors_corrected: dict[str, float] = field(default_factory=dict)
    covariance_corrected: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    correction_lag: int = 0
    det_r: float = float("nan")
    start_det_r: float = float("nan")
    reference_det_r: float = float("nan")

    def relative_std(self) -> dict[str, float]:
        """Standard error / |estimate| per free parameter (inf for a zero estimate)."""
        return {
            k: (self.std_errors[k] / abs(self.estimates[k]) if self.estimates[k] else np.inf)
            for k in self.names
        }

    def summary(self) -> dict[str, object]:
        """A JSON-friendly summary."""
        return {
            "model": self.model_name,
            "method": self.method,
            "estimates": dict(self.estimates),
            "std_errors": dict(self.std_errors),
            "std_errors_corrected": dict(self.std_errors_corrected),
            "correlation": self.correlation.tolist(),
            "names": list(self.names),
            "cost": self.cost,
            "iterations": self.iterations,
            "converged": self.converged,
            "at_bounds": list(self.at_bounds),
            "fit": {
                m.name: {
                    "tic": dict(zip(self.outputs, m.quality.tic.tolist(), strict=True)),
                    "r_squared": dict(zip(self.outputs, m.quality.r_squared.tolist(), strict=True)),
                }
                for m in self.maneuvers
            },
        }


# ------------------------------------------------------------------------------------------
_HALVINGS = 4  # halvings of a failed undamped Gauss-Newton step before damping


def _as_list(maneuvers: Maneuver | Sequence[Maneuver]) -> list[Maneuver]:
    mans = [maneuvers] if isinstance(maneuvers, Maneuver) else list(maneuvers)
    if not mans:
        raise EstimationError("no maneuvers given")
    names = [m.name for m in mans]
    if len(set(names)) != len(names):
        mans = [
            Maneuver(m.t, m.signals, m.name or f"#{i}", m.meta) if not m.name else m
            for i, m in enumerate(mans)
        ]
    return mans


def start_values(
    model: Model,
    maneuvers: Sequence[Maneuver],
    c: Mapping[str, float],
    start: Mapping[str, float] | None,
    start_method: str,
    constant_inputs: Sequence[str] = (),
) -> tuple[dict[str, float], str]:
    """Start values: ``start`` where given, else equation error (where the model has an
    equation-error form and the channels exist), else the model's parameter values."""
    vals = model.values()
    used = "model defaults"
    if start:
        for k in start:
            model.parameter(k)
        vals.update({k: float(v) for k, v in start.items()})
        used = "given"
    missing = [n for n in model.free if not start or n not in start]
    if missing and start_method == "equation_error" and model.regressions:
        from analysis.estimation.equation_error import equation_error

        ee = equation_error(model, maneuvers, c, skip_missing=True, constant_inputs=constant_inputs)
        got = [n for n in missing if n in ee.estimates]
        for n in got:
            p = model.parameter(n)
            vals[n] = float(np.clip(ee.estimates[n], p.lower, p.upper))
        if got:
            used = "equation error" if not start else "given + equation error"
    elif start_method not in ("equation_error", "model"):
        raise EstimationError("start_method must be 'equation_error' or 'model'")
    return vals, used


def output_error(
    model: Model,
    maneuvers: Maneuver | Sequence[Maneuver],
    aircraft: AircraftConstants | Mapping[str, float] | None = None,
    *,
    start: Mapping[str, float] | None = None,
    start_method: str = "equation_error",
    x0_free: bool | Sequence[str] = True,
    x0_values: Sequence[Mapping[str, float]] | None = None,
    bias_free: bool | Sequence[str] = True,
    constant_inputs: Sequence[str] = (),
    interpolation: str = "linear",
    full_r: bool = False,
    max_iter: int = 50,
    tol_cost: float = 1e-4,
    tol_param: float = 1e-7,
    tol_sd: float = 0.05,
    fd_step: float = 1e-5,
    raise_on_max_iter: bool = True,
    progress: Callable[[int, float], None] | None = None,
    consider: Mapping[str, float] | None = None,
    data_terms: Sequence[DataTerm] = (),
    _gain: np.ndarray | None = None,
    _method: str = "output_error",
) -> OutputErrorResult:
    """Maximum-likelihood output-error estimate of ``model``'s free parameters.

    ``maneuvers`` share the model parameters; each has its own initial states (``x0_free``:
    True, False or state names) and output biases (``bias_free``). ``constant_inputs`` holds
    e.g. qbar and V at trim. Returns estimates with Cramer-Rao standard errors; raises
    EstimationError for a missing channel, a singular information matrix (naming the
    parameters), divergence, or no convergence in ``max_iter`` iterations.
    ``progress(iteration, cost)``, when given, is called after each accepted iteration.
    ``consider`` maps fixed parameters to the 1-sigma uncertainty of their fixed values: the
    reported covariance and standard errors (plain and corrected) include it,
    P + S Pc S' (``analysis.estimation.consider``); the noise-only ones are in
    ``extra["std_errors_noise_only"]``, the terms in ``extra["consider"]``. ``data_terms``
    (``analysis.estimation.data_consider``): corrections applied to the data (sensor
    calibration) with their 1-sigma; their effect on the estimate is added the same way
    (``extra["data_consider"]``).
    """
    t_start = time.perf_counter()
    mans = _as_list(maneuvers)
    c = constants_dict(aircraft)
    model.check_constants(c)
    cons_sigma = check_consider(model, consider or {})
    preps = [
        prepare(model, m, constant_inputs=constant_inputs, interpolation=interpolation, constants=c)
        for m in mans
    ]
    # x0_values: per maneuver, initial states replacing the smoothed first sample (the value
    # of a fixed state, the start of a free one)
    for p, xv in zip(preps, x0_values or (), strict=False):
        for k, v in xv.items():
            p.x0[model.states.index(k)] = float(v)
    vals, used = start_values(model, mans, c, start, start_method, constant_inputs)
    x_meas = None
    if _gain is not None:
        x_meas = []
        for p in preps:
            p.maneuver.require(list(model.state_channels), "stabilised output error")
            x_meas.append(np.stack([p.maneuver[ch] for ch in model.state_channels], axis=-1))
    prob = _Problem(
        model, preps, c, vals, x0_free, bias_free, interpolation, _gain, x_meas, fd_step
    )
    if prob.n == 0:
        raise EstimationError("nothing to estimate: no free parameters, initial states or biases")
    th = prob.initial()
    # start output biases at the mean residual of the start model (bias sensitivity = 1)
    res, sens, cols = prob.sensitivities(th)
    if not all(np.all(np.isfinite(v)) for v in res + sens):
        raise EstimationError(
            "simulation with the start values diverged (non-finite outputs); give better start "
            "values, or use stabilised output error for an unstable aircraft"
        )
    lay = prob.layout
    for i, v in enumerate(res):
        o = lay.offsets[i] + len(lay.x0_idx[i])
        for j, s in enumerate(lay.bias_idx[i]):
            b = float(np.mean(v[:, s]))
            th[o + j] = b
            v[:, s] -= b
    zall = np.concatenate([p.z for p in preps], axis=0)
    floor = np.maximum(1e-14 * np.var(zall, axis=0), 1e-300)
    r = _estimate_r(res, full_r, floor)
    w = np.linalg.inv(r)
    det_r = start_det_r = float(np.linalg.det(r))
    ref_det_r = np.nan
    if used != "equation error" and model.regressions:
        ref_det_r = _reference_det_r(prob, mans, c, constant_inputs, full_r, floor)
    history: list[Iteration] = []
    converged = False
    lam = 0.0
    it = 0
    for it in range(1, max_iter + 1):
        cost = _cost(res, w)
        m, g = prob.normal_equations(sens, res, cols, w)
        singular_check(m, lay.names)
        dm = np.diag(np.diag(m))
        # the undamped Gauss-Newton step: the distance to the minimum of the local quadratic
        # model, which the convergence test judges (a damped or shortened step is no sign of
        # convergence: along a weakly identified direction it is much shorter)
        gn = _bounded_step(m, g, th, prob.lower, prob.upper)
        try:
            sd = np.sqrt(np.abs(np.diag(np.linalg.inv(m))))
            step_sd = float(np.max(np.abs(gn) / sd))
        except np.linalg.LinAlgError:
            step_sd = np.inf
        step_rel = float(np.max(np.abs(gn) / np.maximum(np.abs(th), prob.scale)))
        accepted = False
        while True:
            delta = gn if lam == 0.0 else _bounded_step(m + lam * dm, g, th, prob.lower, prob.upper)
            # undamped steps that raise the cost are first shortened (halved up to
            # ``_HALVINGS`` times) along the Gauss-Newton direction, then damped
            fractions = (1.0,) if lam > 0.0 else tuple(0.5**k for k in range(_HALVINGS + 1))
            for frac in fractions:
                th_new = np.clip(th + frac * delta, prob.lower, prob.upper)
                new_sens = None
                cost_new = np.inf
                if np.all(np.isfinite(th_new)):
                    # every trial computes the sensitivities too: the batch costs about as much
                    # as the nominal row alone (per-step overhead dominates), and an accepted
                    # step then needs no further integration
                    res_new, new_sens, new_cols = prob.sensitivities(th_new)
                    cost_new = _cost(res_new, w)
                    if not all(np.all(np.isfinite(x)) for x in new_sens):
                        cost_new = np.inf
                if cost_new <= cost:
                    accepted = True
                    break
            if accepted:
                lam = 0.0 if lam <= 1e-4 else lam / 10.0
                break
            lam = 1e-3 if lam == 0.0 else lam * 10.0
            if lam > 1e10:
                break
        if not accepted:
            if it == 1:
                raise EstimationError(
                    "output error diverged: no damped Gauss-Newton step reduces the cost from the "
                    "start values (check the model, the data or the start values)"
                )
            converged = True  # no step reduces the cost: a (local) minimum
            break
        th = th_new
        if new_sens is None:
            res_new, new_sens, new_cols = prob.sensitivities(th)
        res, sens, cols = res_new, new_sens, new_cols
        r = _estimate_r(res, full_r, floor)
        w = np.linalg.inv(r)
        det_new = float(np.linalg.det(r))
        history.append(Iteration(cost_new, det_new, step_rel, lam, frac))
        if progress is not None:
            progress(it, float(cost_new))
        rel_det = abs(det_new - det_r) / max(abs(det_r), 1e-300)
        det_r = det_new
        if (rel_det < tol_cost and step_sd < tol_sd) or step_rel < tol_param:
            converged = True
            break
    if not converged and raise_on_max_iter:
        last = history[-1].max_rel_step if history else np.nan
        raise EstimationError(
            f"output error did not converge in {max_iter} iterations "
            f"(last relative parameter step {last:.3g}); "
            "raise max_iter, improve start values or fix poorly identified parameters"
        )
    # Cramer-Rao bounds at the final estimate (its sensitivities are already computed)
    m, _ = prob.normal_equations(sens, res, cols, w)
    singular_check(m, lay.names)
    cov = np.linalg.inv(m)
    cov_c, lag = corrected_covariance(cov, sens, res, cols, w)
    std_noise = np.sqrt(np.diag(cov))
    # the identifiability diagnostics (correlation) are the data's: noise-only covariance
    corr_all = cov / np.outer(std_noise, std_noise)
    cons = consider_covariance(prob, th, w, cons_sigma)
    overrides = list(x0_values or ())

    def reprepare(man: Maneuver, orig: Prepared) -> Prepared:
        new = prepare(model, man, constant_inputs=constant_inputs, interpolation=interpolation,
                      constants=c)  # fmt: skip
        i = next(j for j, p in enumerate(preps) if p is orig)
        for k in overrides[i] if i < len(overrides) else {}:  # given initial states stay
            new.x0[model.states.index(k)] = orig.x0[model.states.index(k)]
        return new

    dcons = data_consider(prob, th, m, sens, cols, w, data_terms, reprepare)
    cov, cov_c = cov + cons.added + dcons.added, cov_c + cons.added + dcons.added
    std = np.sqrt(np.diag(cov))
    std_c = std_from(cov_c)
    ng = lay.n_global
    estimates = dict(vals)
    for j, n in enumerate(prob.free):
        estimates[n] = float(th[j])
    at_bounds = tuple(
        lay.names[i] for i in range(prob.n) if th[i] <= prob.lower[i] or th[i] >= prob.upper[i]
    )
    fits = []
    for i, prep in enumerate(preps):
        x0, bias = prob._unpack(th, i)
        o = lay.offsets[i]
        nxf = len(lay.x0_idx[i])
        x0_std = {model.states[s]: float(std[o + j]) for j, s in enumerate(lay.x0_idx[i])}
        b_std = {model.outputs[s]: float(std[o + nxf + j]) for j, s in enumerate(lay.bias_idx[i])}
        y = prep.z - res[i]
        fits.append(
            ManeuverFit(
                name=prep.maneuver.name,
                x0=dict(zip(model.states, x0.tolist(), strict=True)),
                x0_std=x0_std,
                bias=dict(zip(model.outputs, bias.tolist(), strict=True)),
                bias_std=b_std,
                t=prep.maneuver.t,
                z=prep.z,
                y=y,
                quality=fit_quality(prep.z, y),
            )
        )
    return OutputErrorResult(
        model_name=model.name,
        method=_method,
        names=tuple(prob.free),
        estimates=estimates,
        std_errors={n: float(std[j]) for j, n in enumerate(prob.free)},
        covariance=cov[:ng, :ng],
        correlation=corr_all[:ng, :ng],
        outputs=model.outputs,
        r=r,
        cost=_cost(res, w),
        iterations=it,
        converged=converged,
        history=tuple(history),
        maneuvers=tuple(fits),
        at_bounds=at_bounds,
        start={n: vals[n] for n in prob.free},
        start_method=used,
        wall_time_s=time.perf_counter() - t_start,
        extra={"full_covariance": cov, "full_covariance_corrected": cov_c,
               "labels": tuple(lay.names),
               "std_errors_noise_only": {n: float(std_noise[j]) for j, n in enumerate(prob.free)},
               "consider": cons.summary(tuple(prob.free)),
               "data_consider": dcons.summary(tuple(prob.free))},
        std_errors_corrected={n: float(std_c[j]) for j, n in enumerate(prob.free)},
        covariance_corrected=cov_c[:ng, :ng],
        correction_lag=lag,
        det_r=float(np.linalg.det(r)),
        start_det_r=start_det_r,
        reference_det_r=float(ref_det_r),
    )  # fmt: skip


def _reference_det_r(
    prob: _Problem,
    mans: Sequence[Maneuver],
    c: Mapping[str, float],
    constant_inputs: Sequence[str],
    full_r: bool,
    floor: np.ndarray,
) -> float:
    """det(R) at the equation-error start values (initial states from the data, output biases
    at the mean residual): what a fit started there begins from; NaN when equation error
    cannot run or its model diverges."""
    try:
        ee, _ = start_values(prob.model, mans, c, None, "equation_error", constant_inputs)
    except EstimationError:
        return np.nan
    th = prob.initial()
    th[: prob.layout.n_global] = [ee[n] for n in prob.free]
    res = prob.residuals(th)
    if not all(np.all(np.isfinite(v)) for v in res):
        return np.nan
    lay = prob.layout
    for i, v in enumerate(res):
        for s in lay.bias_idx[i]:
            v[:, s] -= np.mean(v[:, s])
    return float(np.linalg.det(_estimate_r(res, full_r, floor)))
