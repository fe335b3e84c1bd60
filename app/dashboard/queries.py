"""Plain catalog queries behind the dashboard: a Catalog in, DataFrames and dicts out (SI units).

No Streamlit here (``data.py`` caches these); no analysis maths either, only reads, joins and
the small writes a reviewer makes (reviews, saved designs). Functions that belong in the core
are listed in docs/dashboard.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from sqlalchemy import func, select

from ftdb.catalog import Catalog, CatalogError
from ftdb.models import (
    Aircraft,
    AnalysisRun,
    AuditEntry,
    Campaign,
    Channel,
    CheckResult,
    Configuration,
    DragPolar,
    Estimate,
    Flight,
    InputDesign,
    Maneuver,
    Record,
    RecordFile,
    Review,
    RunInput,
    TestPoint,
)
from ftdb.reviews import REVIEW_VERDICTS, list_reviews, review_status
from ftdb.reviews import add_review as add_review  # the dashboard's one review write

from .downsample import DEFAULT_POINTS, minmax

VERDICTS = REVIEW_VERDICTS
REVIEW_COLUMNS = ["id", "verdict", "applies_to", "comment", "reviewer", "created_at"]

# Tables whose max id and row count make up the catalog version (audit log covers edits).
_VERSION_TABLES = (
    AuditEntry,
    Aircraft,
    Flight,
    Record,
    Maneuver,
    CheckResult,
    AnalysisRun,
    Estimate,
    Review,
    DragPolar,
    InputDesign,
    TestPoint,
    Campaign,
)


def version(cat: Catalog) -> tuple[int | str, ...]:
    """A cheap fingerprint of the catalog's content: (max id, row count) of the main tables and
    the newest maneuver update time.

    Any insert, delete, audited edit or maneuver update (such as test-point matching) changes
    it; it keys the dashboard's query cache. One SQL statement (a few ms at 100k maneuvers).
    """
    cols = []
    for model in _VERSION_TABLES:
        pk = model.__table__.primary_key.columns.values()[0]
        cols.append(select(func.coalesce(func.max(pk), 0)).scalar_subquery())
        cols.append(select(func.count()).select_from(model).scalar_subquery())
    cols.append(select(func.max(Maneuver.updated_at)).scalar_subquery())
    with cat.engine.connect() as conn:
        row = conn.execute(select(*cols)).one()
    return (*(int(v) for v in row[:-1]), str(row[-1]))


# -- overview ---------------------------------------------------------------------------------
def counts(cat: Catalog) -> dict[str, int]:
    """Row counts of the main tables."""
    tables = {
        "aircraft": Aircraft,
        "flights": Flight,
        "records": Record,
        "maneuvers": Maneuver,
        "checks": CheckResult,
        "analysis runs": AnalysisRun,
        "estimates": Estimate,
        "reviews": Review,
        "drag polars": DragPolar,
        "input designs": InputDesign,
        "test points": TestPoint,
    }
    cols = [select(func.count()).select_from(m).scalar_subquery() for m in tables.values()]
    with cat.engine.connect() as conn:
        row = conn.execute(select(*cols)).one()
    return dict(zip(tables, (int(v) for v in row), strict=True))


def recent_records(cat: Catalog, n: int = 10) -> pd.DataFrame:
    """The last ``n`` ingested records with their flight and status."""
    q = (
        select(
            Record.id,
            Record.source_name,
            Record.format,
            Flight.sortie,
            Aircraft.name.label("aircraft"),
            Record.duration.label("duration_s"),
            Record.status,
            Record.ingested_at,
            Record.ingested_by,
        )
        .outerjoin(Flight, Flight.id == Record.flight_id)
        .outerjoin(Aircraft, Aircraft.id == Flight.aircraft_id)
        .order_by(Record.id.desc())
        .limit(n)
    )
    return _frame(cat, q)


def recent_runs(cat: Catalog, n: int = 10) -> pd.DataFrame:
    """The last ``n`` analysis runs."""
    q = (
        select(
            AnalysisRun.id,
            AnalysisRun.kind,
            AnalysisRun.method,
            AnalysisRun.model,
            Aircraft.name.label("aircraft"),
            AnalysisRun.status,
            AnalysisRun.started_at,
            AnalysisRun.duration_s,
            AnalysisRun.created_by,
        )
        .outerjoin(Aircraft, Aircraft.id == AnalysisRun.aircraft_id)
        .order_by(AnalysisRun.id.desc())
        .limit(n)
    )
    return _frame(cat, q)


def checks(
    cat: Catalog,
    *,
    record_id: int | None = None,
    verdicts: Sequence[str] | None = None,
    names: Sequence[str] | None = None,
    limit: int | None = 2000,
) -> pd.DataFrame:
    """Check results (newest first), optionally of one record, some verdicts or check names."""
    q = (
        select(
            CheckResult.id,
            CheckResult.record_id,
            Record.source_name.label("record"),
            CheckResult.maneuver_id,
            CheckResult.name,
            CheckResult.channel,
            CheckResult.verdict,
            CheckResult.message,
            CheckResult.created_at,
        )
        .join(Record, Record.id == CheckResult.record_id)
        .order_by(CheckResult.id.desc())
    )
    if record_id is not None:
        q = q.where(CheckResult.record_id == record_id)
    if verdicts:
        q = q.where(CheckResult.verdict.in_(list(verdicts)))
    if names:
        q = q.where(CheckResult.name.in_(list(names)))
    if limit:
        q = q.limit(limit)
    return _frame(cat, q)


def check_verdict_counts(cat: Catalog) -> pd.DataFrame:
    """Count of check results per check name and verdict."""
    q = (
        select(CheckResult.name, CheckResult.verdict, func.count().label("n"))
        .group_by(CheckResult.name, CheckResult.verdict)
        .order_by(CheckResult.name)
    )
    return _frame(cat, q)


def check_names(cat: Catalog) -> list[str]:
    with cat.session() as s:
        return list(s.scalars(select(CheckResult.name).distinct().order_by(CheckResult.name)))


def check_figures(cat: Catalog, check_id: int) -> dict[str, Any]:
    """The figures JSON of one check result plus its identifying fields."""
    with cat.session() as s:
        c = s.get(CheckResult, check_id)
        if c is None:
            raise CatalogError(f"no check result {check_id}")
        return {
            "id": c.id,
            "record_id": c.record_id,
            "maneuver_id": c.maneuver_id,
            "name": c.name,
            "channel": c.channel,
            "verdict": c.verdict,
            "message": c.message,
            "figures": dict(c.figures or {}),
        }


def compatibility_checks(cat: Catalog) -> pd.DataFrame:
    """Check results holding a compatibility summary (figures with 'parameters')."""
    df = checks(cat, limit=None)
    if df.empty:
        return df
    mask = df["name"].str.contains("compat", case=False, na=False)
    return df[mask].reset_index(drop=True)


# -- flights, records, time histories ---------------------------------------------------------
def filter_options(cat: Catalog) -> dict[str, list[Any]]:
    """Values present in the catalog for the filter widgets."""
    with cat.session() as s:
        return {
            "aircraft": list(s.scalars(select(Aircraft.name).order_by(Aircraft.name))),
            "types": list(s.scalars(select(Maneuver.type).distinct().order_by(Maneuver.type))),
            "configurations": list(
                s.scalars(select(Configuration.name).distinct().order_by(Configuration.name))
            ),
            "sorties": list(s.scalars(select(Flight.sortie).distinct().order_by(Flight.sortie))),
            "sources": list(
                s.scalars(select(Maneuver.source).distinct().order_by(Maneuver.source))
            ),
        }


def flights(cat: Catalog, *, aircraft: str | None = None, text: str = "") -> pd.DataFrame:
    """Flights with record and maneuver counts; ``text`` filters sortie, crew and notes."""
    df = pd.DataFrame(cat.list_flights(aircraft))
    if df.empty:
        return pd.DataFrame(
            columns=["id", "aircraft", "sortie", "date", "crew", "records", "maneuvers", "notes"]
        )
    if text:
        hay = df["sortie"].astype(str) + " " + df["crew"].astype(str) + " " + df["notes"]
        df = df[hay.str.contains(text, case=False, regex=False)]
    return df.reset_index(drop=True)


def records(cat: Catalog, flight_id: int | None = None) -> pd.DataFrame:
    """Records (of one flight)."""
    return pd.DataFrame(cat.list_records(flight_id))


def record_detail(cat: Catalog, record_id: int) -> dict[str, Any]:
    return cat.record_detail(record_id)


def record_maneuvers(cat: Catalog, record_id: int) -> pd.DataFrame:
    """Maneuvers of one record (time range [s], type, quality)."""
    from ftdb.query import query_maneuvers

    return query_maneuvers(cat, record=record_id, with_runs=False)


def time_history(
    cat: Catalog,
    record_id: int,
    channels: Sequence[str],
    t0: float | None = None,
    t1: float | None = None,
    max_points: int = DEFAULT_POINTS,
) -> dict[str, dict[str, Any]]:
    """Channels of a record over [t0, t1] s, each min-max downsampled to ``max_points``.

    Returns ``{channel: {"t": array [s], "y": array [SI], "unit": str, "n": raw sample count}}``.
    """
    if not channels:
        return {}
    frames = cat.read_channels(record_id, list(channels), t0, t1)
    units = _channel_units(cat, record_id)
    out: dict[str, dict[str, Any]] = {}
    for frame in frames.values():
        t = frame.index.to_numpy(dtype=float)
        for name in frame.columns:
            y = frame[name].to_numpy(dtype=float)
            # NaN stays in (the line breaks there, so gaps and slower channels show as such);
            # a slower rate group's blanks are dropped by the store, not here.
            td, yd = minmax(t, y, max_points)
            out[name] = {"t": td, "y": yd, "unit": units.get(name, ""), "n": int(y.size)}
    return {c: out[c] for c in channels if c in out}


def _channel_units(cat: Catalog, record_id: int) -> dict[str, str]:
    with cat.session() as s:
        q = select(Channel.name, Channel.unit).where(Channel.record_id == record_id)
        return dict(s.execute(q).tuples().all())


def record_span(cat: Catalog, record_id: int) -> tuple[float, float]:
    """First and last sample time [s] of a record over its store files."""
    with cat.session() as s:
        lo, hi = s.execute(
            select(func.min(RecordFile.t_first_ns), func.max(RecordFile.t_last_ns)).where(
                RecordFile.record_id == record_id
            )
        ).one()
    if lo is None:
        raise CatalogError(f"record {record_id} has no time histories")
    return float(lo) / 1e9, float(hi) / 1e9


# -- maneuvers --------------------------------------------------------------------------------
def maneuvers(cat: Catalog, **filters: Any) -> pd.DataFrame:
    """The core maneuver query (ftdb.query.query_maneuvers) with the page's filters, plus a
    ``runs`` column (ids of the analysis runs that used each maneuver).

    The runs are looked up here from run_inputs alone: the core's ``with_runs`` joins
    analysis_runs, which makes SQLite scan every run (1.2 s at 5,000 runs, 100k maneuvers).
    """
    from ftdb.query import query_maneuvers

    df = query_maneuvers(cat, with_runs=False, **filters)
    found: dict[int, list[int]] = {}
    ids = [int(i) for i in df["id"]] if len(df) else []
    with cat.session() as s:
        for lo in range(0, len(ids), 900):
            q = select(RunInput.maneuver_id, RunInput.run_id).where(
                RunInput.maneuver_id.in_(ids[lo : lo + 900])
            )
            for mid, rid in s.execute(q).tuples():
                found.setdefault(mid, []).append(rid)
    df["runs"] = [sorted(found.get(i, [])) for i in ids]
    return df


def count_maneuvers(cat: Catalog, **filters: Any) -> int:
    """How many maneuvers match (same filters, no limit)."""
    from ftdb.query import ManeuverFilter

    filters.pop("limit", None)
    with cat.session() as s:
        if not any(v is not None for v in filters.values()):
            return int(s.scalar(select(func.count()).select_from(Maneuver)) or 0)
        stmt = ManeuverFilter(**filters).statement().order_by(None)
        return int(s.scalar(select(func.count()).select_from(stmt.subquery())) or 0)


def maneuver_histories(
    cat: Catalog,
    maneuver_ids: Sequence[int],
    channels: Sequence[str],
    *,
    pad: float = 2.0,
    max_points: int = DEFAULT_POINTS,
) -> list[dict[str, Any]]:
    """Time histories of maneuvers, time relative to each maneuver's start [s].

    One entry per maneuver: ``{"id", "label", "series": {channel: {"t", "y", "unit"}}}``;
    channels a record lacks are left out of its series.
    """
    with cat.session() as s:
        rows = s.execute(
            select(Maneuver.id, Maneuver.record_id, Maneuver.t_start, Maneuver.t_end, Maneuver.type)
            .where(Maneuver.id.in_(list(maneuver_ids)))
            .order_by(Maneuver.id)
        ).all()
    out = []
    for mid, rid, t0, t1, mtype in rows:
        have = set(_channel_units(cat, rid))
        wanted = [c for c in channels if c in have]
        series = time_history(cat, rid, wanted, max(0.0, t0 - pad), t1 + pad, max_points)
        for v in series.values():
            v["t"] = v["t"] - t0
        out.append({"id": mid, "label": f"#{mid} {mtype}", "duration": t1 - t0, "series": series})
    return out


def relabel(cat: Catalog, maneuver_id: int, **labels: Any) -> dict[str, Any]:
    """Change a maneuver's labels (audited by the core)."""
    from ftdb.maneuvers import relabel as core_relabel

    return core_relabel(cat, maneuver_id, **labels)


def channel_names(cat: Catalog, record_ids: Sequence[int] | None = None) -> list[str]:
    """Channel names present in the given records (or in any record)."""
    q = select(Channel.name).distinct().order_by(Channel.name)
    if record_ids is not None:
        q = q.where(Channel.record_id.in_(list(record_ids)))
    with cat.session() as s:
        return list(s.scalars(q))


def maneuver_record_ids(cat: Catalog, maneuver_ids: Sequence[int]) -> list[int]:
    with cat.session() as s:
        q = select(Maneuver.record_id).where(Maneuver.id.in_(list(maneuver_ids))).distinct()
        return list(s.scalars(q))


# -- analysis runs and estimates --------------------------------------------------------------
def runs(cat: Catalog, *, kind: str | None = None, limit: int | None = 5000) -> pd.DataFrame:
    """Analysis runs with aircraft, estimate count and review status (ftdb.reviews)."""
    n_est = select(Estimate.run_id, func.count().label("n")).group_by(Estimate.run_id).subquery()
    q = (
        select(
            AnalysisRun.id,
            AnalysisRun.kind,
            AnalysisRun.method,
            AnalysisRun.model,
            Aircraft.name.label("aircraft"),
            AnalysisRun.status,
            func.coalesce(n_est.c.n, 0).label("estimates"),
            AnalysisRun.started_at,
            AnalysisRun.created_by,
        )
        .outerjoin(Aircraft, Aircraft.id == AnalysisRun.aircraft_id)
        .outerjoin(n_est, n_est.c.run_id == AnalysisRun.id)
        .order_by(AnalysisRun.id.desc())
    )
    if kind:
        q = q.where(AnalysisRun.kind == kind)
    if limit:
        q = q.limit(limit)
    df = _frame(cat, q)
    with cat.session() as s:
        verdict = review_status(s, df["id"].tolist() if len(df) else [])
    df["review"] = [verdict.get(i, "") for i in df["id"]] if len(df) else []
    return df


def run_kinds(cat: Catalog) -> list[str]:
    with cat.session() as s:
        return list(s.scalars(select(AnalysisRun.kind).distinct().order_by(AnalysisRun.kind)))


def run_detail(cat: Catalog, run_id: int) -> dict[str, Any]:
    """One run: its fields, estimates (value, Cramér–Rao bound), inputs, result and reviews."""
    with cat.session() as s:
        run = s.get(AnalysisRun, run_id)
        if run is None:
            raise CatalogError(f"no analysis run {run_id}")
        ac = s.get(Aircraft, run.aircraft_id) if run.aircraft_id else None
        base_cols = ["id", "parameter", "value", "std_error", "relative_pct", "unit",
                     "maneuver_id"]  # fmt: skip
        est = pd.DataFrame(
            [
                {
                    "id": e.id,
                    "parameter": e.parameter,
                    "value": e.value,
                    "std_error": e.std_error,
                    "relative_pct": (
                        100.0 * abs(e.std_error / e.value)
                        if e.std_error is not None and e.value
                        else None
                    ),
                    "unit": e.unit,
                    "maneuver_id": e.maneuver_id,
                    # Scalar extras (e.g. the Mach band of a polar estimate) as columns.
                    **{
                        k: v
                        for k, v in (e.extra or {}).items()
                        if k not in base_cols and (v is None or isinstance(v, int | float | str))
                    },
                }
                for e in run.estimates
            ]
        )
        if est.empty:
            est = pd.DataFrame(columns=base_cols)
        return {
            "id": run.id,
            "kind": run.kind,
            "method": run.method,
            "model": run.model,
            "aircraft": ac.name if ac else None,
            "aircraft_id": run.aircraft_id,
            "status": run.status,
            "error": run.error,
            "parameters": dict(run.parameters or {}),
            "code_version": run.code_version,
            "started_at": run.started_at,
            "duration_s": run.duration_s,
            "created_by": run.created_by,
            "result": dict(run.result or {}),
            "store_path": run.store_path,
            "estimates": est,
            "inputs": [i.maneuver_id for i in run.inputs if i.maneuver_id is not None],
            "review": review_status(s, [run.id]).get(run.id, ""),
            "reviews": pd.DataFrame(list_reviews(s, run.id), columns=REVIEW_COLUMNS),
        }


def run_series(cat: Catalog, store_path: str | None) -> pd.DataFrame | None:
    """The time histories a run stored (measured, model, residual columns), or None."""
    if not store_path:
        return None
    if not cat.store.exists(store_path):
        raise CatalogError(f"store file {store_path} of this run is missing")
    return cat.store.read_frame(store_path)


RUN_SERIES_KEYS = ("maneuver_id", "validation")


def split_run_series(frame: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """A stored run frame per maneuver: ``{"maneuver 3": frame, "maneuver 7 (validation)":
    ...}`` when it has a ``maneuver_id`` column (the derivatives job's layout), else
    ``{"all": frame}``; the key columns (``maneuver_id``, ``validation``) are dropped."""
    if "maneuver_id" not in frame.columns:
        return {"all": frame}
    out: dict[str, pd.DataFrame] = {}
    for mid, g in frame.groupby("maneuver_id", sort=False):
        held = "validation" in g.columns and bool(g["validation"].max() > 0)
        label = f"maneuver {int(mid)}" + (" (validation)" if held else "")
        out[label] = g.drop(columns=[c for c in RUN_SERIES_KEYS if c in g.columns])
    return out


def pair_series(columns: Sequence[str]) -> list[dict[str, str | None]]:
    """Group stored run columns into outputs: measured, model and residual column names.

    Recognised names: ``X`` or ``X_measured`` / ``X_meas`` (measured), ``X_model`` / ``X_pred``
    (model output; ``X_reconstructed`` for compatibility checks), ``X_residual`` / ``X_res``.
    """
    cols = set(columns)
    suffix = {
        "_measured": "measured",
        "_meas": "measured",
        "_model": "model",
        "_pred": "model",
        "_reconstructed": "model",
        "_residual": "residual",
        "_res": "residual",
    }
    groups: dict[str, dict[str, str | None]] = {}
    for c in columns:
        for suf, role in suffix.items():
            if c.endswith(suf):
                base = c[: -len(suf)]
                groups.setdefault(base, {"output": base})[role] = c
                break
    for base, g in groups.items():
        if "measured" not in g and base in cols:
            g["measured"] = base
    return [
        {
            "output": g["output"],
            "measured": g.get("measured"),
            "model": g.get("model"),
            "residual": g.get("residual"),
        }
        for g in groups.values()
        if g.get("model") or g.get("residual")
    ]


def series_pairs(frame: pd.DataFrame) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Time [s] and, per output, the measured / model / residual arrays of a stored frame
    (residual = measured - model when not stored)."""
    t = frame.index.to_numpy(dtype=float)
    out = []
    for g in pair_series(list(frame.columns)):
        meas = frame[g["measured"]].to_numpy(dtype=float) if g["measured"] else None
        model = frame[g["model"]].to_numpy(dtype=float) if g["model"] else None
        if g["residual"]:
            res = frame[g["residual"]].to_numpy(dtype=float)
        else:
            res = meas - model if meas is not None and model is not None else None
        out.append({"output": g["output"], "measured": meas, "model": model, "residual": res})
    return t, out


def parameters(cat: Catalog, kind: str | None = "derivatives") -> list[str]:
    """Parameter names estimated by runs (of one kind)."""
    q = select(Estimate.parameter).distinct().order_by(Estimate.parameter)
    if kind:
        q = q.join(AnalysisRun, AnalysisRun.id == Estimate.run_id).where(AnalysisRun.kind == kind)
    with cat.session() as s:
        return list(s.scalars(q))


def estimates_across(
    cat: Catalog, parameter: str, *, kind: str | None = "derivatives", aircraft: str | None = None
) -> pd.DataFrame:
    """Every estimate of ``parameter`` with the flight condition and configuration it came from.

    The condition is the estimate's maneuver, or the first input maneuver of its run.
    Columns: estimate_id, run_id, value, std_error, maneuver_id, mach, altitude [m],
    alpha_trim [rad], configuration, aircraft, aircraft_id, review (latest run verdict).
    """
    first_input = (
        select(RunInput.run_id, func.min(RunInput.maneuver_id).label("mid"))
        .group_by(RunInput.run_id)
        .subquery()
    )
    mid = func.coalesce(Estimate.maneuver_id, first_input.c.mid)
    q = (
        select(
            Estimate.id.label("estimate_id"),
            Estimate.run_id,
            Estimate.value,
            Estimate.std_error,
            Estimate.unit,
            mid.label("maneuver_id"),
            AnalysisRun.aircraft_id,
            Aircraft.name.label("aircraft"),
        )
        .join(AnalysisRun, AnalysisRun.id == Estimate.run_id)
        .outerjoin(first_input, first_input.c.run_id == Estimate.run_id)
        .outerjoin(Aircraft, Aircraft.id == AnalysisRun.aircraft_id)
        .where(Estimate.parameter == parameter)
        .order_by(Estimate.id)
    )
    if kind:
        q = q.where(AnalysisRun.kind == kind)
    if aircraft:
        q = q.where(Aircraft.name == aircraft)
    df = _frame(cat, q)
    cols = ["mach", "altitude", "alpha_trim", "configuration"]
    if df.empty:
        for c in cols + ["review"]:
            df[c] = []
        return df
    mids = [int(m) for m in df["maneuver_id"].dropna().unique()]
    cond_q = (
        select(
            Maneuver.id,
            Maneuver.mach,
            Maneuver.altitude,
            Maneuver.alpha_trim,
            Configuration.name.label("configuration"),
        )
        .outerjoin(Configuration, Configuration.id == Maneuver.configuration_id)
        .where(Maneuver.id.in_(mids))
    )
    cond = _frame(cat, cond_q).rename(columns={"id": "maneuver_id"})
    df = df.merge(cond, on="maneuver_id", how="left")
    df["configuration"] = df["configuration"].fillna("unknown")
    with cat.session() as s:
        verdict = review_status(s, df["run_id"].unique().tolist())
    df["review"] = [verdict.get(int(r), "") for r in df["run_id"]]
    return df


def predicted_curve(
    cat: Catalog, aircraft_id: int | None, parameter: str, x_name: str
) -> dict[str, Any] | None:
    """The predicted (wind-tunnel / CFD) value of a derivative from Aircraft.predicted.

    A number gives a constant; a table ``{x_name: [...], "value": [...]}`` (or
    ``{x_name: [...], parameter: [...]}``) gives a curve. None when not predicted.
    """
    if aircraft_id is None:
        return None
    with cat.session() as s:
        ac = s.get(Aircraft, aircraft_id)
        pred = dict(ac.predicted or {}) if ac else {}
    value = pred.get(parameter)
    if isinstance(value, int | float) and not isinstance(value, bool):
        return {"constant": float(value)}
    if isinstance(value, dict) and x_name in value:
        ys = value.get("value", value.get(parameter))
        if ys is not None:
            return {"x": [float(v) for v in value[x_name]], "y": [float(v) for v in ys]}
    return None


def faired_curve(
    x: np.ndarray, y: np.ndarray, se: np.ndarray | None = None, *, degree: int = 2, n: int = 50
) -> tuple[np.ndarray, np.ndarray] | None:
    """A weighted least-squares polynomial fairing y(x) (weights 1/se) for display, or None
    when there are too few distinct points."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    w = None
    if se is not None:
        se = np.asarray(se, dtype=float)
        ok &= np.isfinite(se) & (se > 0)
    x, y = x[ok], y[ok]
    deg = min(degree, np.unique(x).size - 1)
    if deg < 1:
        return None
    if se is not None:
        w = 1.0 / se[ok]
    coef = np.polyfit(x, y, deg, w=w)
    xs = np.linspace(x.min(), x.max(), n)
    return xs, np.polyval(coef, xs)


# -- drag polars ------------------------------------------------------------------------------
def polars(cat: Catalog) -> pd.DataFrame:
    """Drag polars with their run, aircraft and figures (CD0, k, e, (L/D)max)."""
    q = (
        select(
            DragPolar.id,
            DragPolar.run_id,
            AnalysisRun.method,
            Aircraft.name.label("aircraft"),
            DragPolar.mach_low,
            DragPolar.mach_high,
            DragPolar.mach_mean,
            DragPolar.cd0,
            DragPolar.cd0_se,
            DragPolar.k,
            DragPolar.k_se,
            DragPolar.oswald_e,
            DragPolar.ld_max,
            DragPolar.cl_ld_max,
            DragPolar.n_points,
            DragPolar.points_path,
            DragPolar.details,
        )
        .join(AnalysisRun, AnalysisRun.id == DragPolar.run_id)
        .outerjoin(Aircraft, Aircraft.id == AnalysisRun.aircraft_id)
        .order_by(DragPolar.run_id, DragPolar.id)
    )
    df = _frame(cat, q)
    # The polar job writes one row per fitted band in band order: the points file's ``band``.
    df["band"] = df.groupby("run_id").cumcount() if len(df) else []
    return df


def polar_points(
    cat: Catalog,
    points_path: str | None,
    *,
    band: int | None = None,
    mach_range: tuple[float, float] | None = None,
) -> pd.DataFrame | None:
    """The CL–CD points of one polar band (columns CL, CD and, when stored, mach), or None
    when the run stored none for it.

    A points file of the polar job holds every band of the run: the points used in band
    ``band`` are those with ``band == band`` and ``flags == 0``. A model-based run assigns
    no points to bands; then (as without a ``band`` column) the unflagged points inside
    ``mach_range`` are taken.
    """
    if not points_path or not cat.store.exists(points_path):
        return None
    df = cat.store.read_frame(points_path)
    df = df.rename(columns={c: c.upper() for c in df.columns if c.lower() in ("cl", "cd")})
    if "flags" in df.columns:
        df = df[df["flags"] == 0]
    in_band = df["band"] == band if band is not None and "band" in df.columns else None
    if in_band is not None and in_band.any():
        df = df[in_band]
    elif mach_range is not None and "mach" in df.columns:
        df = df[(df["mach"] >= mach_range[0]) & (df["mach"] <= mach_range[1])]
    elif in_band is not None:
        df = df[in_band]
    ok = np.isfinite(df["CL"]) & np.isfinite(df["CD"]) if {"CL", "CD"} <= set(df) else None
    return df[ok] if ok is not None and ok.any() else None


def polar_curve(
    cd0: float,
    k: float,
    cl: np.ndarray,
    *,
    cd0_se: float | None = None,
    k_se: float | None = None,
    cov_cd0_k: float = 0.0,
    z: float = 1.959963984540054,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """CD = CD0 + k CL^2 over ``cl`` with a ``z``-sigma confidence band (None without SEs).

    var(CD) = se(CD0)^2 + CL^4 se(k)^2 + 2 CL^2 cov(CD0, k).
    """
    cl = np.asarray(cl, dtype=float)
    cd = cd0 + k * cl**2
    if cd0_se is None or k_se is None or not (math.isfinite(cd0_se) and math.isfinite(k_se)):
        return cd, None, None
    var = cd0_se**2 + cl**4 * k_se**2 + 2.0 * cl**2 * (cov_cd0_k or 0.0)
    half = z * np.sqrt(np.maximum(var, 0.0))
    return cd, cd - half, cd + half


# -- test points and designs ------------------------------------------------------------------
def campaigns(cat: Catalog) -> pd.DataFrame:
    from ftdb.testpoints import list_campaigns

    return pd.DataFrame(
        list_campaigns(cat), columns=["id", "name", "aircraft", "test_points", "description"]
    )


def coverage(cat: Catalog, campaign: int | str) -> pd.DataFrame:
    """Coverage rows of a campaign (ftdb.testpoints.coverage) with a configuration label."""
    from ftdb.testpoints import coverage as core_coverage

    df = pd.DataFrame(core_coverage(cat, campaign))
    if df.empty:
        return df
    df["config_label"] = [config_label(c) for c in df["configuration"]]
    return df


def config_label(cfg: dict[str, Any] | None) -> str:
    """A short label of a test point's configuration labels ('any' when none)."""
    if not cfg:
        return "any"
    if "name" in cfg:
        return str(cfg["name"])
    return ", ".join(f"{k}={v}" for k, v in sorted(cfg.items()))


def test_points(cat: Catalog) -> pd.DataFrame:
    """Every test point with its campaign (for linking designs)."""
    q = (
        select(
            TestPoint.id,
            Campaign.name.label("campaign"),
            TestPoint.name,
            TestPoint.maneuver_type,
            TestPoint.altitude,
            TestPoint.mach,
            TestPoint.input_design_id,
        )
        .join(Campaign, Campaign.id == TestPoint.campaign_id)
        .order_by(TestPoint.id)
    )
    return _frame(cat, q)


def aircraft_list(cat: Catalog) -> pd.DataFrame:
    return pd.DataFrame(
        cat.list_aircraft(),
        columns=[
            "id",
            "name",
            "type",
            "registration",
            "s_ref_m2",
            "b_ref_m",
            "c_ref_m",
            "configurations",
            "flights",
        ],
    )


def aircraft_definition(cat: Catalog, aircraft_id: int) -> dict[str, Any]:
    """The aircraft's definition as loaded (TOML keys, docs/architecture.md)."""
    with cat.session() as s:
        ac = s.get(Aircraft, aircraft_id)
        if ac is None:
            raise CatalogError(f"no aircraft {aircraft_id}")
        return dict(ac.definition or {})


def input_designs(cat: Catalog) -> pd.DataFrame:
    q = (
        select(
            InputDesign.id,
            InputDesign.name,
            InputDesign.kind,
            Aircraft.name.label("aircraft"),
            InputDesign.created_at,
            InputDesign.created_by,
        )
        .outerjoin(Aircraft, Aircraft.id == InputDesign.aircraft_id)
        .order_by(InputDesign.id.desc())
    )
    return _frame(cat, q)


def save_design(
    cat: Catalog,
    *,
    name: str,
    kind: str,
    parameters: dict[str, Any],
    metrics: dict[str, Any],
    signal: dict[str, Any],
    aircraft_id: int | None = None,
    test_point_id: int | None = None,
    user: str | None = None,
) -> int:
    """Store an input design (and link it to a test point); audited. Returns its id."""
    if not name.strip():
        raise CatalogError("a design needs a name")
    with cat.session() as s:
        who = cat.get_user(s, user).name
        row = InputDesign(
            name=name.strip(),
            kind=kind,
            aircraft_id=aircraft_id,
            parameters=parameters,
            metrics=metrics,
            signal=signal,
            created_by=who,
        )
        s.add(row)
        s.flush()
        changes: dict[str, Any] = {"name": row.name, "kind": kind}
        if test_point_id is not None:
            tp = s.get(TestPoint, test_point_id)
            if tp is None:
                raise CatalogError(f"no test point {test_point_id}")
            changes["test_point_id"] = test_point_id
            cat.audit(
                s,
                "test_point",
                tp.id,
                "set_design",
                {"input_design_id": [tp.input_design_id, row.id]},
                user=user,
            )
            tp.input_design_id = row.id
        cat.audit(s, "input_design", row.id, "create", changes, user=user)
        return row.id


# -- helpers ----------------------------------------------------------------------------------
def _frame(cat: Catalog, q: Any) -> pd.DataFrame:
    with cat.engine.connect() as conn:
        res = conn.execute(q)
        return pd.DataFrame(res.all(), columns=list(res.keys()))
