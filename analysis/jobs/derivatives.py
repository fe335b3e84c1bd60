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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analysis.estimation import EstimationError
from analysis.jobs.derivatives_estimate import _estimate, _start, _validate
from analysis.jobs.derivatives_record import _modes, _output_units, write_series
from analysis.jobs.derivatives_setup import (
    BUILTIN_MODELS,
    DEFAULT_ABSENT,
    DEFAULT_ABSENT_REGRESSION,
    DEFAULT_BIASES,
    FLIGHT_PHASE,
    INERTIAL,
    METHODS,
    MOMENT_BIASES,
    OPTIONAL,
    PREDICTED_FIXED,
    _build_model,
    _constants,
    _definition_position,
    _load,
    _predicted_fixes,
    accelerations_at_cg,
    check_request,
    import_plugins,
    with_maneuver_constants,
)
from analysis.jobs.jsonable import finite
from analysis.jobs.lookup import maneuver_aircraft, resolve_maneuvers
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
