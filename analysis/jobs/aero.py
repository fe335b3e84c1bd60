"""Aerodynamic database job: accepted estimates of an aircraft configuration -> fitted and
fused tables (``analysis.aero``) -> a new version in ``aero_databases`` with the runs used.

An estimate counts when its run's latest run-level review is ``accepted``, its own latest
review (if any) is not a rejection or repeat, the run did not flag it poorly identified, and
it has a finite standard error; CD0 and k come from drag-polar runs only, every other term
from derivative runs. The lateral constant terms (CY0, Cl0, Cn0) are never tabulated from
flight: a run estimates them as what makes the maneuvers' moments balance, which is trim
asymmetry and the control-position sensors' biases (Clda times the aileron bias is a Cl0),
not aerodynamics; they stay at the prediction. The bound used is the larger of the run's plain and
coloured-residual standard errors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from sqlalchemy import func, select

from analysis.aero.database import POLAR_TERMS, AeroTables, build_tables, predicted_terms
from analysis.aero.fit import DEFAULT_STEP, OUTLIER_LIMIT, Grid, default_breakpoints
from analysis.aero.fusion import PRIOR_FLOOR, PRIOR_FRACTION
from analysis.jobs.jsonable import finite
from ftdb.catalog import Catalog, RequestError
from ftdb.estimates import estimates_frame
from ftdb.models import AeroDatabase, AeroDatabaseRun, AnalysisRun, Estimate, Review
from ftdb.runs import code_version

#: Constant terms of the lateral axis: left at the prediction (module docstring).
LATERAL_CONSTANTS = ("CY0", "Cl0", "Cn0")
#: Axes a table may use (estimates_frame columns).
AXES = ("alpha", "mach", "altitude", "qbar")


def _latest_verdicts(s: Any, run_ids: Sequence[int]) -> dict[tuple[int, int | None], str]:
    rows = s.execute(
        select(Review.run_id, Review.estimate_id, Review.verdict)
        .where(Review.run_id.in_(list(run_ids)))
        .order_by(Review.id)
    ).tuples()
    return {(r, e): v for r, e, v in rows}


def accepted_estimates(
    catalog: Catalog, aircraft: str, configuration: str
) -> tuple[pd.DataFrame, list[str]]:
    """The estimates that count (module docstring) with their condition, and notes on what was
    left out."""
    frame = estimates_frame(catalog, aircraft=aircraft, status=("done", "warn"))
    notes: list[str] = []
    mixed = {int(r) for r, c in zip(frame["run_id"], frame["configuration"], strict=True)
             if c and "+" in c and configuration in c.split("+")}  # fmt: skip
    for rid in sorted(mixed):
        notes.append(f"run {rid}: maneuvers of several configurations, left out")
    frame = frame[frame["configuration"] == configuration].copy()
    if frame.empty:
        return frame, notes
    run_ids = sorted({int(r) for r in frame["run_id"]})
    with catalog.session() as s:
        verdicts = _latest_verdicts(s, run_ids)
        results = dict(s.execute(select(AnalysisRun.id, AnalysisRun.result)
                                 .where(AnalysisRun.id.in_(run_ids))).tuples().all())  # fmt: skip
        extras = dict(s.execute(select(Estimate.id, Estimate.extra)
                                .where(Estimate.id.in_([int(i) for i in frame["estimate_id"]])))
                      .tuples().all())  # fmt: skip
    keep = []
    for _, r in frame.iterrows():
        rid, eid = int(r["run_id"]), int(r["estimate_id"])
        # CD0 and k of the database are the drag polar's (a polar run's), not a model term's
        wrong_kind = (r["parameter"] in POLAR_TERMS) != (r["kind"] == "polar")
        if verdicts.get((rid, None)) != "accepted" or wrong_kind:
            keep.append(False)
            continue
        own = verdicts.get((rid, eid))
        poor = (results.get(rid) or {}).get("poorly_identified") or []
        if own in ("rejected", "repeat"):
            notes.append(f"run {rid} {r['parameter']}: estimate {own}, left out")
            keep.append(False)
        elif r["parameter"] in LATERAL_CONSTANTS:
            notes.append(f"run {rid} {r['parameter']}: a lateral constant term (trim asymmetry, "
                         "control-sensor biases), left at the prediction")  # fmt: skip
            keep.append(False)
        elif r["parameter"] in poor:
            notes.append(f"run {rid} {r['parameter']}: poorly identified, left out")
            keep.append(False)
        else:
            keep.append(True)
    frame = frame[keep].copy()
    corrected = [
        ((extras.get(int(e)) or {}).get("std_error_corrected")) for e in frame["estimate_id"]
    ]
    se = frame["std_error"].to_numpy(float)
    cse = np.array([np.nan if c is None else float(c) for c in corrected])
    frame["std_error"] = np.where(np.isfinite(cse), np.fmax(se, cse), se)
    bad = ~np.isfinite(frame["std_error"].to_numpy(float)) | (frame["std_error"] <= 0)
    for _, r in frame[bad].iterrows():
        notes.append(f"run {int(r['run_id'])} {r['parameter']}: no standard error, left out")
    frame = frame[~bad].copy()
    # a polar estimate sits at the middle of its Mach band
    band = (frame["mach_lo"] + frame["mach_hi"]) / 2.0
    frame["mach"] = np.where(np.isfinite(band), band, frame["mach"])
    return frame, notes


def _grid(
    axes: Sequence[str], frame: pd.DataFrame, breakpoints: Mapping[str, Sequence[float]]
) -> Grid:
    bps = []
    for a in axes:
        if a in breakpoints:
            bps.append(tuple(float(v) for v in breakpoints[a]))
            continue
        vals = frame[a].to_numpy(float) if len(frame) else np.array([])
        if not np.isfinite(vals).any():
            raise RequestError(
                f"no accepted estimate has a {a} to place the table's breakpoints; accept runs "
                f"(ftdb runs review RUN accepted) or give the breakpoints (--breakpoints {a}=...)"
            )
        bps.append(default_breakpoints(vals, DEFAULT_STEP[a]))
    try:
        return Grid(tuple(axes), tuple(bps))
    except ValueError as exc:
        raise RequestError(f"breakpoints: {exc}") from None


def build_database(
    catalog: Catalog,
    aircraft: str,
    *,
    configuration: str | None = None,
    axes: Sequence[str] = ("alpha", "mach"),
    breakpoints: Mapping[str, Sequence[float]] | None = None,
    prior_fraction: float = PRIOR_FRACTION,
    prior_floor: float = PRIOR_FLOOR,
    outlier_limit: float = OUTLIER_LIMIT,
    user: str | None = None,
) -> dict[str, Any]:
    """Build and store a new database version; returns its summary (:func:`database_summary`).

    ``configuration`` defaults to the aircraft's first (reference) configuration; ``axes`` the
    table axes among :data:`AXES`; ``breakpoints`` axis -> values (SI) replacing the default
    (every 2 deg alpha, 0.05 Mach, 1000 m, 2000 Pa covering the data plus one node each side).
    Refused (RequestError) when the axes, configuration or prediction cannot give a database.
    """
    axes = tuple(axes)
    bad_axes = [a for a in axes if a not in AXES] or (["(none)"] if not axes else [])
    if bad_axes or len(set(axes)) != len(axes):
        raise RequestError(
            f"axes {', '.join(axes) or '(none)'}: use distinct names of {', '.join(AXES)}"
        )
    if not (0 < prior_fraction < 10) or prior_floor <= 0 or outlier_limit <= 0:
        raise RequestError("prior fraction must be in (0, 10), prior floor and outlier limit > 0")
    breakpoints = dict(breakpoints or {})
    unknown = set(breakpoints) - set(axes)
    if unknown:
        raise RequestError(
            f"breakpoints for {', '.join(sorted(unknown))}: not a table axis ({', '.join(axes)})"
        )
    with catalog.session() as s:
        ac = catalog.aircraft(s, aircraft)
        names = [c.name for c in ac.configurations]
        config = configuration or (names[0] if names else "")
        if config not in names:
            raise RequestError(
                f"{ac.name} has no configuration {config!r}; use one of {', '.join(names)}"
            )
        predicted = predicted_terms(ac.predicted or {})
        uncertainty = dict((ac.predicted or {}).get("uncertainty") or {})
        for key, u in uncertainty.items():
            if isinstance(u, bool) or not isinstance(u, int | float) or not u > 0 or u == math.inf:
                raise RequestError(f"aircraft {ac.name} [predicted.uncertainty] {key} = {u!r}: "
                                   "must be a positive number (1-sigma, per rad)")  # fmt: skip
        ac_name, ac_id, reference = ac.name, ac.id, names[0]
    frame, notes = accepted_estimates(catalog, ac_name, config)
    deriv = frame[~frame["parameter"].isin(POLAR_TERMS)] if len(frame) else frame
    grid = _grid(axes, deriv if len(deriv) else frame, breakpoints)
    if "mach" in axes:
        polar_grid = Grid(("mach",), (grid.breakpoints[axes.index("mach")],))
    else:
        polar_grid = _grid(("mach",), frame, {})
    tables = build_tables(frame, predicted, grid, polar_grid, uncertainty=uncertainty,
                          fraction=prior_fraction, floor=prior_floor,
                          outlier_limit=outlier_limit)  # fmt: skip
    warnings = list(tables.warnings)
    if frame.empty:
        warnings.append(
            f"no accepted estimate for {ac_name} {config}: the database is the prediction"
        )
    if config != reference:
        warnings.append(f"the prediction refers to configuration {reference!r}; its CL0, Cm0, "
                        f"CD0 and k may not hold for {config!r}")  # fmt: skip
    used = frame.groupby("run_id").size().to_dict() if len(frame) else {}
    with catalog.session() as s:
        who = catalog.require_editor(s, user)
        last = s.scalar(select(func.max(AeroDatabase.version))
                        .where(AeroDatabase.aircraft_id == ac_id,
                               AeroDatabase.configuration == config))  # fmt: skip
        row = AeroDatabase(
            aircraft_id=ac_id, configuration=config, version=int(last or 0) + 1,
            status="warn" if warnings else "done", warnings={"warnings": warnings, "notes": notes},
            axes=grid.to_dict(), tables=tables.tables_dict(),
            points=finite({"points": tables.points}),
            settings=tables.settings, code_version=code_version(), created_by=who.name,
            runs=[AeroDatabaseRun(run_id=int(r), n_estimates=int(n)) for r, n in used.items()],
        )  # fmt: skip
        s.add(row)
        s.flush()
        catalog.audit(s, "aero_database", row.id, "create",
                      {"aircraft": ac_name, "configuration": config, "version": row.version,
                       "runs": sorted(int(r) for r in used)}, user=user)  # fmt: skip
        return database_summary(row, ac_name)


def database_summary(row: AeroDatabase, aircraft: str) -> dict[str, Any]:
    """A database row as a JSON-ready dict (without the tables)."""
    return {
        "id": row.id, "aircraft": aircraft, "configuration": row.configuration,
        "version": row.version, "status": row.status,
        "warnings": list((row.warnings or {}).get("warnings", [])),
        "notes": list((row.warnings or {}).get("notes", [])),
        "axes": dict(row.axes), "runs": [r.run_id for r in row.runs],
        "n_estimates": sum(r.n_estimates for r in row.runs),
        "diagnostics": dict((row.settings or {}).get("diagnostics") or {}),
        "validation": dict(row.validation or {}), "created_at": row.created_at,
        "created_by": row.created_by, "code_version": row.code_version,
    }  # fmt: skip


def load_database(
    catalog: Catalog, aircraft: str, *, configuration: str | None = None, version: int | None = None
) -> tuple[dict[str, Any], AeroTables]:
    """(summary, tables) of a stored database: the newest version unless ``version`` is given;
    RequestError when there is none."""
    with catalog.session() as s:
        ac = catalog.aircraft(s, aircraft)
        config = configuration or (ac.configurations[0].name if ac.configurations else "")
        q = select(AeroDatabase).where(AeroDatabase.aircraft_id == ac.id,
                                       AeroDatabase.configuration == config)  # fmt: skip
        if version is not None:
            q = q.where(AeroDatabase.version == version)
        row = s.scalar(q.order_by(AeroDatabase.version.desc()).limit(1))
        if row is None:
            which = f"version {version}" if version is not None else "database"
            raise RequestError(f"{ac.name} {config} has no aero {which}; build one first "
                               f"(ftdb aero build {ac.name} --configuration {config})")  # fmt: skip
        warned = tuple((row.warnings or {}).get("warnings", []))
        points = (row.points or {}).get("points")
        tables = AeroTables.from_stored(row.tables, points, row.settings, warned)
        return database_summary(row, ac.name), tables


def list_databases(catalog: Catalog, aircraft: str | None = None) -> list[dict[str, Any]]:
    """Every stored database version (newest first), without tables."""
    from ftdb.models.aircraft import Aircraft

    with catalog.session() as s:
        q = select(AeroDatabase, Aircraft.name).join(
            Aircraft, Aircraft.id == AeroDatabase.aircraft_id
        )
        if aircraft is not None:
            q = q.where(AeroDatabase.aircraft_id == catalog.aircraft(s, aircraft).id)
        rows = s.execute(q.order_by(AeroDatabase.id.desc())).tuples().all()
        return [database_summary(r, name) for r, name in rows]


def store_validation(catalog: Catalog, database_id: int, validation: Mapping[str, Any],
                     *, user: str | None = None) -> None:  # fmt: skip
    """Attach a proof of match to a database version (audited)."""
    with catalog.session() as s:
        catalog.require_editor(s, user)
        row = s.get(AeroDatabase, database_id)
        if row is None:
            raise RequestError(f"no aero database {database_id}")
        row.validation = dict(validation)
        catalog.audit(s, "aero_database", row.id, "validate",
                      {"maneuvers": validation.get("maneuvers", [])}, user=user)  # fmt: skip


#: Maneuver types flown laterally (the rest are compared in pitch).
LATERAL_TYPES = ("dutch_roll", "aileron_roll", "rudder_input", "bank_to_bank", "steady_sideslip")
_CHANNELS = ("de", "da", "dr", "alpha", "q", "theta", "beta", "p", "r", "phi", "vtas", "h")


def validate_database(
    catalog: Catalog,
    aircraft: str,
    maneuvers: Sequence[int],
    *,
    configuration: str | None = None,
    version: int | None = None,
    keep_hz: float = 10.0,
    store: bool = True,
    user: str | None = None,
) -> dict[str, Any]:
    """Fly the database (updated) and the prediction (predicted) through each held-out
    maneuver (``analysis.aero.validate``) and, with ``store``, keep the result on the database
    version: TIC per output and maneuver, their means, and the overlays at ``keep_hz``.
    RequestError for a maneuver of another aircraft or configuration or one the database used."""
    from analysis.aero.validate import aircraft_model, fly_maneuver, summarise
    from ftdb.models import Maneuver, RunInput
    from ftdb.runs import apply_sensor_corrections, maneuver_data, sensor_corrections

    if not maneuvers:
        raise RequestError("name the held-out maneuvers to fly (maneuver ids)")
    summary, tables = load_database(catalog, aircraft, configuration=configuration,
                                    version=version)  # fmt: skip
    config = summary["configuration"]
    # the prediction as the database holds it (0 for a term the aircraft file lacks)
    predicted = {n: c.prior for n, c in tables.coefficients.items()}
    with catalog.session() as s:
        ac = catalog.aircraft(s, aircraft)
        definition = dict(ac.definition or {})
        cfg_ids = {c.name: c.id for c in ac.configurations}
        used = set(s.scalars(select(RunInput.maneuver_id)
                             .where(RunInput.run_id.in_(summary["runs"] or [-1]))))  # fmt: skip
        rows = {
            m.id: m for m in s.scalars(select(Maneuver).where(Maneuver.id.in_(list(maneuvers))))
        }
        for mid in maneuvers:
            m = rows.get(int(mid))
            if m is None:
                raise RequestError(f"no maneuver {mid}")
            if m.aircraft_id != ac.id or m.configuration_id != cfg_ids.get(config):
                raise RequestError(f"maneuver {mid} is not flown by {ac.name} in {config}")
            if m.id in used:
                raise RequestError(f"maneuver {mid} went into the database (a run it used); "
                                   "validate on maneuvers held out of the build")  # fmt: skip
        conds = {m.id: (m.type, m.alpha_trim, m.mach, m.record_id) for m in rows.values()}
    per: list[dict[str, Any]] = []
    for mid in maneuvers:
        mtype, alpha, mach, record_id = conds[int(mid)]
        data = maneuver_data(catalog, int(mid), list(_CHANNELS))
        frame = data.on_time_base(list(_CHANNELS))
        corrections = sensor_corrections(catalog, record_id, int(mid))
        raw = {c: frame[c].to_numpy(float) for c in _CHANNELS}
        chans = apply_sensor_corrections(raw, corrections)
        t = frame.index.to_numpy(float)
        lead = t - t[0] <= 0.5
        outputs = OUTPUTS_LATERAL if mtype in LATERAL_TYPES else OUTPUTS_PITCH
        entry: dict[str, Any] = {"maneuver": int(mid), "type": mtype, "outputs": list(outputs)}
        for which, aero in (("updated", tables.at(alpha=alpha, mach=mach,
                                                  **_extra_axes(tables, chans, lead))),
                            ("predicted", predicted)):  # fmt: skip
            model = aircraft_model(definition, config, aero)
            flown = fly_maneuver(
                model, t, {c: chans[c] for c in ("de", "da", "dr")},
                {o: chans[o] for o in outputs}, altitude=float(np.mean(chans["h"][lead])),
                vtas=float(np.mean(chans["vtas"][lead])),
            )  # fmt: skip
            step = max(1, int(round(1.0 / (keep_hz * (flown.t[1] - flown.t[0])))))
            entry[which] = {
                "tic": flown.tic, "trim": flown.trim,
                "t": flown.t[::step].round(3).tolist(),
                "measured": {k: v[::step].tolist() for k, v in flown.measured.items()},
                "simulated": {k: v[::step].tolist() for k, v in flown.simulated.items()},
            }  # fmt: skip
        per.append(entry)
    result = {"maneuvers": [int(m) for m in maneuvers], "per_maneuver": per,
              "summary": summarise(per), "database_version": summary["version"]}  # fmt: skip
    result = finite(result)  # JSON has no NaN (a measured gap, an undefined TIC)
    if store:
        store_validation(catalog, summary["id"], result, user=user)
    return result


OUTPUTS_PITCH = ("alpha", "q", "theta")
OUTPUTS_LATERAL = ("beta", "p", "r", "phi")


def _extra_axes(tables: AeroTables, chans: Mapping[str, np.ndarray], lead: np.ndarray) -> dict:
    """Altitude / qbar of a maneuver when the tables have those axes."""
    out: dict[str, float] = {}
    axes = set(tables.grid.axes)
    if "altitude" in axes:
        out["altitude"] = float(np.mean(chans["h"][lead]))
    if "qbar" in axes:
        from ftdb import atmosphere as isa

        h, v = float(np.mean(chans["h"][lead])), float(np.mean(chans["vtas"][lead]))
        out["qbar"] = 0.5 * float(isa.density(h)) * v * v
    return out
