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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from analysis.estimation import EstimationError
from analysis.jobs.derivatives_checks import estimate_extra
from analysis.jobs.derivatives_checks import warnings as check_warnings
from analysis.jobs.derivatives_estimate import _estimate, _start, _validate
from analysis.jobs.derivatives_plan import make_plan
from analysis.jobs.derivatives_record import _modes, _output_units, write_series
from analysis.jobs.derivatives_setup import (
    BUILTIN_MODELS,
    FLIGHT_PHASE,
    METHODS,
    accelerations_at_cg,
    check_request,
    import_plugins,
    with_maneuver_constants,
)
from analysis.jobs.jsonable import finite
from ftdb.catalog import Catalog, CatalogError

__all__ = [
    "BUILTIN_MODELS",
    "DerivativesJobResult",
    "accelerations_at_cg",
    "check_derivatives",
    "check_request",
    "METHODS",
    "demo_plan",
    "demo_run",
    "demo_runs",
    "import_plugins",
    "run_derivatives",
    "with_maneuver_constants",
    "write_series",
]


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
    warnings: tuple[str, ...] = ()  # fit diagnostics that warn: the run's status is 'warn'
    std_errors_corrected: dict[str, float] = field(default_factory=dict)  # coloured residuals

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
            "warnings": list(self.warnings),
            "std_errors_corrected": dict(self.std_errors_corrected),
        }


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
    start: str | Mapping[str, float] | None = None,
    x0: str | Mapping[str, Any] | None = None,
    max_iter: int | None = None,
    tol: float | None = None,
    gain: float | str | Mapping[str, float] | None = None,
    interpolation: str | None = None,
    noise: str | Mapping[str, float] | None = None,
    force: bool = False,
    progress: Callable[[int, float], None] | None = None,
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
    value (``[predicted]``) when the caller neither frees, fixes nor removes them (default:
    the model's ``predicted`` terms, for the built-in models CLq, CLadot and Cmadot of the
    short-period and longitudinal models and CYp, CYda of the lateral one; ``()``: none);
    unless ``force``, the terms of a control input that does not move on the maneuvers are
    fixed there too (``analysis.jobs.derivatives_prior``). The prediction's 1-sigma
    (``[predicted.uncertainty]``, else 20 % of its magnitude) is carried into the standard
    errors of every method (consider covariance; noise-only ones in the diagnostics); a term
    to fix without a prediction is left out and the run warns. The values used are in the
    run parameters (``predicted_fixed``, ``priors``). With ``store_series`` the measured and
    model time histories and residuals are written to one store file (``store_path``).
    ``tags`` are extra entries for the run's parameters (the batch job writes its id there).
    Run controls (output error, stabilised output error, filter error; a control the method
    does not take is refused): ``start`` 'ee' (equation error), 'predicted' (the aircraft's
    ``[predicted]`` values), 'run:ID' (a run's estimates), a TOML/JSON file of name = value,
    or a mapping; default equation error where the model has that form, else predicted.
    ``x0`` per state 'estimate', 'first' (fixed at the raw first sample), 'smoothed' (fixed
    at the smoothed first sample) or a value (``analysis.jobs.derivatives_controls.parse_x0``);
    ``max_iter`` and ``tol`` (relative cost change) of the iteration; ``gain`` K [1/s] of
    soe (one value or per state); ``interpolation`` hold or linear inputs between samples;
    ``noise`` 'diagonal' or 'full' R (oe, soe) or a fixed 1-sigma per output (fem). All are
    recorded in the run's parameters (``controls``). A maneuver whose time base jumps is
    estimated as segments, each with its own initial states and biases (``segments`` in the
    parameters). Unless ``force``, a model that does not fit the maneuvers' type, axis or
    excited inputs is refused (``check_derivatives`` runs only these checks).
    ``progress(iteration, cost)`` is called after each iteration of oe, soe and fem (not
    recorded).
    A bad request (unknown method or model, missing channels or inertias, a control the
    method does not take, a model that does not fit) raises before a run starts; the run is
    stored as failed, with the error, when the estimator raises.
    """
    from ftdb.permissions import check as check_permission
    from ftdb.runs import RunRecorder

    check_permission(catalog, "analyse")  # a viewer is refused before any work

    job = {k: v for k, v in locals().items() if k not in ("catalog", "maneuvers", "progress")}
    p = make_plan(catalog, maneuvers, job)
    mdl, base_mdl, mb, mans, consts = p.mdl, p.base_mdl, p.moment_biases, p.mans, p.consts
    run = RunRecorder(
        catalog, kind="derivatives", method=method, model=model, parameters=p.params, inputs=p.raws
    )
    try:
        with run:
            st = p.start
            if method == "oe" and p.start_what == "ee":
                st = _start(base_mdl, mb, mans, consts)
            e = _estimate(method, mdl, mans, consts, p.man_ids, p.biases, f_in, f_out, st,
                          p.options, progress)  # fmt: skip
            full = mdl.values()
            full.update({k: 0.0 for k in e.excluded if k in full})
            full.update(e.est)
            validation, val_series = {}, []
            # modes of the shared model (the per-maneuver constants do not change them)
            mdl_modes = base_mdl.with_parameters(absent=mb) if mb else base_mdl
            if p.val:
                validation, val_series = _validate(mdl, full, consts, p.val, p.biases)
            modes = _modes(mdl_modes, full, consts, mans[0], p.info.hq_class,
                           category or FLIGHT_PHASE.get(p.params["structure"], "A"))  # fmt: skip
            for k, v in e.est.items():
                run.add_estimate(k, v, e.sd.get(k), mdl.parameter(k).unit,
                                 **estimate_extra(e.result, k))  # fmt: skip
            # derivatives the data barely determine (1-sigma above half the estimate): flagged
            e.result["poorly_identified"] = [
                k for k, v in e.est.items() if k in e.sd and v != 0 and e.sd[k] > 0.5 * abs(v)
            ]
            series = e.series + val_series
            if store_series and series:
                run.store_path = write_series(catalog, series, _output_units(mdl))
            run.result = finite({**e.result, "fit": e.fit, "modes": modes,
                                  "validation": validation})  # fmt: skip
            doubts = [*p.priors.warnings, *p.data_warnings, *check_warnings(e.result)]
            for reason in doubts:  # status warn
                run.warn(reason)
    except Exception as exc:
        # the run is stored as failed; let callers (the batch) know which run holds the error
        if run.run_id is not None:
            with contextlib.suppress(AttributeError):
                exc.ftdb_run_id = run.run_id  # type: ignore[attr-defined]
        raise
    assert run.run_id is not None
    return DerivativesJobResult(
        run_id=run.run_id, method=method, model=model, estimates=dict(e.est),
        std_errors=dict(e.sd), fit=finite(e.fit), modes=modes, maneuver_ids=tuple(p.ids),
        poorly_identified=tuple(e.result["poorly_identified"]),
        validation=finite(validation), stepwise=finite(e.result.get("stepwise", {})),
        store_path=run.store_path,
        maneuver_constants=finite(e.result.get("maneuver_constants", {})),
        warnings=tuple(run.warnings),
        std_errors_corrected=finite(dict(e.result.get("std_errors_corrected") or {})),
    )  # fmt: skip


def check_derivatives(
    catalog: Catalog, maneuvers: str | Sequence[int], **job: Any
) -> dict[str, Any]:
    """Only the request checks of ``run_derivatives(catalog, maneuvers, **job)``: raises
    EstimationError (one line) where the run would be refused; else returns what it would
    run (maneuvers, segments, model, outputs, free parameters, run controls). No run is
    stored and no estimator runs."""
    import inspect

    defaults = {k: v.default for k, v in inspect.signature(run_derivatives).parameters.items()
                if v.kind is v.KEYWORD_ONLY}  # fmt: skip
    unknown = sorted(set(job) - set(defaults))
    if unknown:
        raise EstimationError(f"check_derivatives: unknown option(s) {', '.join(unknown)}")
    return make_plan(catalog, maneuvers, defaults | job).summary()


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


def demo_plan(catalog: Catalog, *, quick: bool = False) -> list[dict[str, Any]]:
    """The derivative runs of the demo catalog, not yet run: per aircraft and configuration,
    one per model over its short-period (and lateral) maneuvers (at most 2 maneuvers when
    ``quick``), by output error, or by filter error where segmentation flagged turbulence (not
    when ``quick``); each summary says which and why (``method_reason``). ``demo_run`` runs
    one."""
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
            out.append({
                "kind": "derivatives", "method": method, "method_reason": reason,
                "model": model, "aircraft": aircraft, "configuration": config, "maneuvers": ids,
            })  # fmt: skip
    return out


def demo_run(catalog: Catalog, item: Mapping[str, Any]) -> dict[str, Any]:
    """Run one ``demo_plan`` item; its summary with status, warnings, run id and estimates.
    A failed run is stored as failed; its error is in the summary."""
    summary = dict(item)
    try:
        res = run_derivatives(catalog, list(item["maneuvers"]), model=item["model"],
                              method=item["method"])  # fmt: skip
    except (EstimationError, CatalogError) as exc:
        summary.update(status="failed", error=str(exc))
    else:
        summary.update(status="warn" if res.warnings else "done",
                       warnings=list(res.warnings), run_id=res.run_id,
                       estimates=res.estimates,
                       levels=res.modes.get("levels"),
                       poorly_identified=list(res.poorly_identified))  # fmt: skip
    return summary


def demo_runs(catalog: Catalog, *, quick: bool = False) -> list[dict[str, Any]]:
    """Every ``demo_plan`` run, one after another (``ftdb demo`` runs them in parallel)."""
    return [demo_run(catalog, item) for item in demo_plan(catalog, quick=quick)]
