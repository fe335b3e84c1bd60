"""The plan of one derivatives run (``analysis.jobs.derivatives``): the request checked and
resolved before a run starts: maneuvers (split at time-base jumps), model, constants, run
controls and the parameters recorded on the run. A request that cannot be right raises
EstimationError here, in one line, before any estimator runs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.estimation import AircraftConstants, EstimationError, Maneuver, Model
from analysis.estimation.data_consider import DataTerm
from analysis.estimation.models import load_if_model_file
from analysis.jobs.derivatives_controls import (
    check_controls,
    check_model_fits,
    estimator_options,
    parse_gain,
    parse_noise,
    parse_x0,
    resolve_start,
    x0_options,
)
from analysis.jobs.derivatives_prior import Priors, hold_still_inputs, resolve_priors
from analysis.jobs.derivatives_setup import (
    DEFAULT_ABSENT,
    DEFAULT_ABSENT_REGRESSION,
    DEFAULT_BIASES,
    INERTIAL,
    MEASURED_RATES,
    MOMENT_BIASES,
    OPTIONAL,
    _build_model,
    _constants,
    _definition_position,
    _load,
    accelerations_at_cg,
    check_request,
    correction_warnings,
    with_maneuver_constants,
)
from analysis.jobs.lookup import AircraftInfo, maneuver_aircraft, resolve_maneuvers
from ftdb.catalog import Catalog

CONTROL_KEYS = ("start", "x0", "max_iter", "tol", "gain", "interpolation", "noise")


@dataclass
class Plan:
    """A checked request: the estimated maneuvers' ids, their segments (``mans``, the
    maneuver id of each in ``man_ids``), held-out segments, the model (with per-maneuver
    constants) and its shared form, biases, constants, the estimator's start and keywords,
    and the parameters recorded on the run."""

    ids: list[int]
    man_ids: list[int]
    mans: list[Maneuver]
    val: list[tuple[int, Maneuver]]
    raws: list[Any]
    mdl: Model
    base_mdl: Model
    moment_biases: tuple[str, ...]
    biases: tuple[str, ...]
    info: AircraftInfo
    consts: AircraftConstants
    start_what: str
    start: dict[str, float] | None
    options: dict[str, Any]
    params: dict[str, Any]
    priors: Priors
    data_warnings: tuple[str, ...] = ()  # doubts about the data the run uses (status warn)

    def summary(self) -> dict[str, Any]:
        """Plain-JSON view of what the run would do."""
        return {
            "maneuvers": self.ids,
            "segments": [m.name for m in self.mans],
            "validation": [m.name for _, m in self.val],
            "free": list(self.mdl.free),
            **{k: self.params[k] for k in ("model", "outputs", "bias_free", "controls")},
        }


def _segments(loaded: list[tuple[list[Maneuver], Any, dict]]) -> dict[str, list[list[float]]]:
    """Per split maneuver: the [start, end] [s since its first sample] of each segment."""
    return {
        str(raw.maneuver_id): [[float(m.t[0]), float(m.t[-1])] for m in segs]
        for segs, raw, _ in loaded
        if len(segs) > 1
    }


def make_plan(catalog: Catalog, maneuvers: Any, job: Mapping[str, Any]) -> Plan:
    """Check and resolve the request ``job`` (the keywords of ``run_derivatives``)."""
    model, method = job["model"], job["method"]
    check_request(method=method)
    check_controls(method, {k: job[k] for k in CONTROL_KEYS})
    ids = resolve_maneuvers(catalog, maneuvers)
    validate = job["validate"]
    val_ids = [] if validate is None else resolve_maneuvers(catalog, validate)
    both = sorted(set(ids) & set(val_ids))
    if both:
        raise EstimationError(f"maneuver(s) {both} cannot be both estimated and validated")
    absent, fixed, moment_biases = job["absent"], job["fixed"], job["moment_biases"]
    mfile = load_if_model_file(model, job["outputs"])  # a .toml model: file, text, hash
    mdl = mfile.model if mfile else _build_model(catalog, ids[0], model, job["outputs"])
    # a model file gets the job defaults (biases, moment biases, fit check) of its structure;
    # its absent terms are its own
    kind = mfile.spec.structure if mfile else model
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
        mb = MOMENT_BIASES.get(kind, ()) if method == "oe" else ()
        mb = tuple(n for n in mb if n in mdl.free)
    else:
        mb = tuple(moment_biases)
        if mb and method != "oe":
            raise EstimationError(f"moment biases per maneuver need method oe, not {method!r}")
        not_free = [n for n in mb if mdl.parameter(n).status != "free"]
        if not_free:
            raise EstimationError(f"moment biases {not_free} are fixed or absent in the model")
    x0 = parse_x0(job["x0"], mdl.states)
    gain = parse_gain(job["gain"], mdl.states)
    noise = parse_noise(job["noise"], mdl.outputs)
    base_mdl = mdl
    mdl = with_maneuver_constants(base_mdl, mb)
    bias_free = job["bias_free"]
    biases = DEFAULT_BIASES.get(kind, ()) if bias_free is None else tuple(bias_free)
    biases = tuple(b for b in biases if b in mdl.outputs)
    needed = list(dict.fromkeys([*mdl.inputs, *mdl.outputs, *base_mdl.state_channels]))
    optional = [*OPTIONAL, *mdl.optional_inputs]
    use_compat = job["use_compatibility"]
    loaded = [_load(catalog, i, needed, use_compat, optional) for i in ids]
    val_loaded = [_load(catalog, i, needed, use_compat, optional) for i in val_ids]
    raws = [x[1] for x in loaded]
    infos = [maneuver_aircraft(catalog, r.maneuver_id, r.info.get("aircraft_id"),
                               r.info.get("configuration_id"), job="estimator",
                               record_id=r.record_id)
             for r in raws + [x[1] for x in val_loaded]]  # fmt: skip
    if len({i.name for i in infos}) > 1:
        raise EstimationError("maneuvers of different aircraft cannot share one estimate")
    info = infos[0]
    accel_position = job["accel_position"]
    if accel_position is not None:
        acc_pos = tuple(float(v) for v in accel_position)
        if len(acc_pos) != 3:
            raise EstimationError(f"accel_position must be (x, y, z) in m, not {accel_position}")
    else:
        acc_pos = _definition_position(info.definition)
    mans = [accelerations_at_cg(m, acc_pos) for segs, _, _ in loaded for m in segs]
    pf_names = job["predicted_fixed"]
    pf_names = mdl.predicted if pf_names is None else pf_names
    chosen = [*(absent or ()), *(fixed or {})]
    priors = resolve_priors(base_mdl, pf_names, info.predicted, chosen, mans,
                            unexcited=not job["force"])  # fmt: skip
    pf = priors.fixed
    if pf or priors.absent:
        base_mdl = base_mdl.with_parameters(fixed=pf, absent=priors.absent)
        mdl = with_maneuver_constants(base_mdl, mb)
    mans = hold_still_inputs(mans, priors.unexcited)
    man_ids = [raw.maneuver_id for segs, raw, _ in loaded for _ in segs]
    val = [(raw.maneuver_id, accelerations_at_cg(m, acc_pos))
           for segs, raw, _ in val_loaded for m in segs]  # fmt: skip
    mass, mass_source = _mass(catalog, mans, man_ids)
    required = tuple(k for k in INERTIAL if k in mdl.constants)  # only those the model uses
    consts = _constants(infos, mass, required)
    if not job["force"]:
        check_model_fits(kind, base_mdl, [(r.maneuver_id, r.info) for r in raws], mans)
    start_what, start = ("ee", None) if regression else resolve_start(
        catalog, job["start"], base_mdl, info.predicted)  # fmt: skip
    options = estimator_options(method, {"max_iter": job["max_iter"], "tol": job["tol"],
                                         "interpolation": job["interpolation"], "gain": gain,
                                         "noise": noise}, mdl)  # fmt: skip
    options.update(x0_options(x0, mdl, mans) if method in ("oe", "soe") else {})
    if priors.sigma:  # every method carries the fixed terms' uncertainty
        options["consider"] = dict(priors.sigma)
    calibration = _calibration(catalog, loaded, needed) if use_compat else []
    if calibration and method in ("oe", "soe", "fem"):
        options["data_terms"] = calibration
    if start_what != "ee":
        options["start_method"] = "model"  # parameters without a start value: the model's
    measured = sorted({c for m in mans for c in MEASURED_RATES if m.has(c)})
    controls = {
        "start": start_what, "start_values": start, "x0": x0 or "default",
        "max_iter": job["max_iter"], "tol": job["tol"], "gain": gain,
        "interpolation": job["interpolation"] or "linear", "noise": noise, "force": job["force"],
        "measured_rates": measured,
    }  # fmt: skip
    params = {
        "maneuvers": ids,
        "model": model,
        "structure": kind,
        **({"model_file": mfile.record()} if mfile else {}),
        "outputs": list(mdl.outputs),
        "bias_free": list(biases),
        "absent": list(ab),
        "fixed": dict(fixed or {}),
        "predicted_fixed": pf,
        "priors": priors.record(),
        "moment_biases": list(mb),
        "accel_position": None if acc_pos is None else list(acc_pos),
        "configurations": sorted({str(i.configuration) for i in infos}),
        "constants": constants_used(mdl, consts),
        "mass_source": mass_source,
        "constants_from_record": sorted({k for i in infos for k in i.record_values}),
        "corrected": bool(use_compat),
        "corrections": loaded[0][2],
        "corrections_by_maneuver": {str(raw.maneuver_id): c for _, raw, c in loaded},
        "calibration_sigma": {t.name: t.sigma for t in calibration},
        "calibration_in_bounds": bool(calibration) and method in ("oe", "soe", "fem"),
        "segments": _segments(loaded + val_loaded),
        "controls": controls,
        "validation": [
            {"maneuver_id": x[1].maneuver_id, "data_hash": x[1].data_hash, "corrections": x[2]}
            for x in val_loaded
        ],  # fmt: skip
    }
    if method == "swr":
        params.update(f_in=job["f_in"], f_out=job["f_out"])
    params.update(job["tags"] or {})
    return Plan(ids, man_ids, mans, val, raws, mdl, base_mdl, mb, biases, info, consts,
                start_what, start, options, params, priors,
                _correction_doubts(loaded, needed))  # fmt: skip


def _calibration(catalog: Catalog, loaded: list[tuple[list[Maneuver], Any, dict]],
                 needed: list[str]) -> list[DataTerm]:  # fmt: skip
    """The corrections' consider terms (``derivatives_calibration``), one set per record."""
    from analysis.jobs.derivatives_calibration import correction_sigmas, data_terms
    from analysis.jobs.derivatives_setup import _qbar_from_qc, _qbar_from_vtas, _qc_from_joint

    per: dict[int, tuple[list[str], dict]] = {}
    for segs, raw, corr in loaded:
        if corr:
            per.setdefault(int(raw.record_id), ([], corr))[0].extend(m.name for m in segs)

    def qbar_from(rid: int, corr: dict) -> str:  # as derivatives_setup._load corrects qbar
        if _qbar_from_vtas(catalog, rid):
            return "vtas"
        qc = any(k in corr for k in ("qc_bias", "qc_scale"))
        return "qc" if qc and _qbar_from_qc(catalog, rid) and _qc_from_joint(catalog, corr) else ""

    rows = [(rid, names, corr, correction_sigmas(catalog, corr), qbar_from(rid, corr))
            for rid, (names, corr) in per.items()]  # fmt: skip
    return data_terms(rows, needed)


def _correction_doubts(loaded: list[tuple[list[Maneuver], Any, dict]],
                       needed: list[str]) -> tuple[str, ...]:  # fmt: skip
    """``correction_warnings`` of the estimated maneuvers, each reason once with the
    maneuvers it concerns."""
    by_reason: dict[str, list[int]] = {}
    for _, raw, corr in loaded:
        for reason in correction_warnings(corr, needed):
            by_reason.setdefault(reason, []).append(int(raw.maneuver_id))
    return tuple(f"maneuver(s) {', '.join(map(str, ids))}: {reason}"
                 for reason, ids in by_reason.items())  # fmt: skip


def _mass(catalog: Catalog, mans: list[Maneuver], man_ids: list[int]):
    """(mass samples [kg] or None, where from): a ``mass`` channel when every maneuver has
    one, else each maneuver's catalog mass (its flight condition: the configuration's
    take-off mass less the fuel burnt, from ``fuel_mass``), else None (the configuration's)."""
    from ftdb.models import Maneuver as ManeuverRow

    if all(m.has("mass") for m in mans):
        return np.concatenate([m["mass"] for m in mans]), "mass channel"
    with catalog.session() as s:
        rows = {i: s.get(ManeuverRow, i) for i in set(man_ids)}
        vals = {i: (r.mass if r is not None else None) for i, r in rows.items()}
    if all(v is not None and np.isfinite(v) and v > 0 for v in vals.values()):
        return np.concatenate([np.full(m.n, float(vals[i])) for m, i in
                               zip(mans, man_ids, strict=True)]), "maneuver condition"  # fmt: skip
    return None, "configuration"


def constants_used(model: Model, consts: AircraftConstants) -> dict[str, float]:
    """The constants ``model`` uses, as the estimator sees them (the model's own defaults,
    e.g. a model file's ``g``, where the aircraft and record give none)."""
    have = {**dict(model.constant_defaults), **consts.as_dict()}
    return {k: float(have[k]) for k in model.constants if k in have and np.isfinite(have[k])}
