"""The estimators of a derivatives run (``analysis.jobs.derivatives``): regression
(equation error, stepwise), output error, stabilised output error and filter error, and the
prediction of held-out maneuvers."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.estimation import EstimationError, Maneuver, Model
from analysis.jobs.derivatives_checks import bounds_and_diagnostics
from analysis.jobs.derivatives_record import Series, _quality, _regression_series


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
    from analysis.estimation.regression import block_correlation

    names, m = block_correlation(regs)
    return {"names": names, "matrix": m.tolist()}


def _stepwise(mdl: Model, mans: Sequence[Maneuver], consts, f_in: float, f_out: float,
              consider: Mapping[str, float] | None = None):  # fmt: skip
    """Stepwise regression of each of the model's equations (partial-F entry and exit, PSE);
    the equation's constant term is the always-included bias. ``consider``: fixed terms'
    1-sigma, carried into the final fits' standard errors."""
    from analysis.estimation.consider import check_consider
    from analysis.estimation.equation_error import fixed_terms, regression_columns
    from analysis.estimation.simulation import constants_dict
    from analysis.estimation.stepwise import stepwise_regression

    if not mdl.regressions:
        raise EstimationError(f"model {mdl.name!r} defines no equation-error form for swr")
    c = constants_dict(consts)
    sigma = check_consider(mdl, consider or {})
    regs, info, skipped, excluded = {}, {}, {}, []
    for reg in mdl.regressions:
        try:
            z, cols, fixed, seg = regression_columns(mdl, mans, c, reg.name)
        except EstimationError as exc:
            skipped[reg.name] = str(exc)
            continue
        const = [k for k, v in cols.items() if np.ptp(v) == 0 and v.size and v[0] != 0]
        bias = const[0] if const else f"{reg.name}_bias"
        cand = {k: v for k, v in cols.items() if k != bias}
        res = stepwise_regression(z, cand, bias_name=bias, f_in=f_in, f_out=f_out, segments=seg,
                                  consider=fixed_terms(mdl, fixed, sigma))  # fmt: skip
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


def _regression_consider(
    mdl: Model, regs: Mapping[str, Any], consider: Mapping[str, float], est: Mapping[str, float]
) -> dict[str, Any]:
    """``consider`` (each fixed term's value, sigma and d(free)/d(term) of the equations it
    enters) and ``std_errors_noise_only`` of regression fits per equation ``regs``."""
    from analysis.estimation.consider import check_consider, merge_summaries

    sigma = check_consider(mdl, consider)
    parts = [r.consider.summary(r.names) for r in regs.values() if r.consider is not None]
    values = {k: mdl.parameter(k).value for k in sigma}
    noise = {k: v for r in regs.values() for k, v in r.std_dict_noise_only().items() if k in est}
    return {"consider": merge_summaries(parts, values, sigma), "std_errors_noise_only": noise}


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


def _estimate(
    method, mdl, mans, consts, ids, biases, f_in, f_out, start=None, options=None, progress=None
) -> _Estimate:
    """Run ``method``; ``ids`` the maneuver id of each of ``mans`` (segments of one maneuver
    share it), ``options`` the run controls' estimator keywords, ``progress(iteration, cost)``
    called by the iterative methods (oe, soe, fem) after each iteration."""
    from analysis.estimation.equation_error import equation_error
    from analysis.estimation.fit_quality import predict
    from analysis.estimation.output_error import output_error
    from analysis.estimation.stabilized import stabilized_output_error

    if method in ("ee", "swr"):
        consider = (options or {}).get("consider") or {}
        if method == "ee":
            ee = equation_error(mdl, mans, consts, skip_missing=True, consider=consider)
            regs, skipped, excluded = ee.regressions, ee.skipped, ()
            result: dict[str, Any] = {"skipped": skipped}
        else:
            regs, info, skipped, excluded = _stepwise(mdl, mans, consts, f_in, f_out, consider)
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
        if consider:  # the fixed terms' uncertainty in the bounds, as oe, soe and fem
            result.update(_regression_consider(mdl, regs, consider, est))
        result.update(bounds_and_diagnostics(method, regressions=regs))
        return _Estimate(est, sd, fit, result, _regression_series(ids, mans, regs), excluded)
    opts = dict(options or {})
    if progress is not None:
        opts["progress"] = progress
    if method == "oe":
        res = output_error(mdl, mans, consts, bias_free=biases, start=start, **opts)
    elif method == "soe":
        res = stabilized_output_error(mdl, mans, consts, bias_free=biases, start=start, **opts)
    else:  # imported here: filter error brings scipy.linalg, which oe does not need
        from analysis.estimation.filter_error import filter_error

        res = filter_error(mdl, mans, consts, bias_free=biases, start=start, **opts)
    est = {k: res.estimates[k] for k in res.names}
    sd = dict(res.std_errors)
    result = {"correlation": {"names": list(res.names), "matrix": res.correlation.tolist()}}
    extra = getattr(res, "extra", None) or {}
    if extra.get("consider"):  # the fixed terms' uncertainty in the bounds (consider)
        result["consider"] = extra["consider"]
        result["std_errors_noise_only"] = extra["std_errors_noise_only"]
    if extra.get("data_consider"):  # the sensor calibration's uncertainty in the bounds
        result["data_consider"] = extra["data_consider"]
        result["std_errors_noise_only"] = extra["std_errors_noise_only"]
    result.update(bounds_and_diagnostics(method, res=res, model=mdl, maneuvers=mans,
                                         aircraft=consts))  # fmt: skip
    corrected = result.get("std_errors_corrected") or {}
    if method in ("oe", "soe") and corrected and all(k in corrected for k in sd):
        # output error's residuals are coloured (model error, input noise, turbulence): the
        # reported bound is the one corrected for it (analysis.estimation.colored), plain
        # Cramer-Rao bounds are optimistic by the std_error_ratio (both stay in the result)
        sd = {k: float(corrected[k]) for k in sd}
        result["std_error_reported"] = "corrected"
    outs = tuple(mdl.outputs)
    if method == "fem":
        fit = {m.name: _quality(outs, q) for m, q in zip(mans, res.quality, strict=True)}
        result.update(process_noise=res.process_noise, iterations=res.iterations)
        # the filter's innovations are not a model time history: the stored model output is
        # the deterministic simulation with the estimates (x0 and biases fitted)
        full = mdl.values() | est
        series = []
        for i, man in zip(ids, mans, strict=True):
            p = predict(mdl, full, man, consts, bias_free=biases or False)
            series.append(Series(i, outs, p.t, p.z, p.y))
    else:
        fit = {man.name: _quality(outs, m.quality)
               for man, m in zip(mans, res.maneuvers, strict=True)}  # fmt: skip
        result.update(iterations=res.iterations, cost=res.cost, start_method=res.start_method,
                      start=dict(res.start))  # fmt: skip
        series = [Series(i, outs, m.t, m.z, m.y) for i, m in zip(ids, res.maneuvers, strict=True)]
        extra = [s for s in mdl.states if s in mdl.parameter_names]  # per-maneuver constants
        if extra:
            result["maneuver_constants"] = {
                man.name.removeprefix("maneuver "): {
                    **{k: m.x0[k] for k in extra},
                    **{f"{k}_std": m.x0_std.get(k, float("nan")) for k in extra}}
                for man, m in zip(mans, res.maneuvers, strict=True)
            }  # fmt: skip
    return _Estimate(est, sd, fit, result, series)


def _validate(mdl, full, consts, val_loaded, biases) -> tuple[dict, list[Series]]:
    """Predict held-out maneuvers with the estimates (their x0 and biases fitted)."""
    from analysis.estimation.fit_quality import predict

    quality, series = {}, []
    outs = tuple(mdl.outputs)
    for mid, man in val_loaded:
        p = predict(mdl, full, man, consts, bias_free=tuple(biases) or False)
        quality[man.name] = _quality(outs, p.quality)
        series.append(Series(mid, outs, p.t, p.z, p.y, validation=True))
    return quality, series
