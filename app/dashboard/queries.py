"""Plain catalog queries behind the dashboard: a Catalog in, DataFrames and dicts out (SI units).

No Streamlit here (``data.py`` caches these); no analysis maths either, only reads, joins and
the small writes a reviewer makes (reviews, saved designs). The queries about analysis runs are
in ``run_queries`` (re-exported here). Functions that belong in the core are listed in
docs/dashboard.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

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
from ftdb.reviews import REVIEW_VERDICTS
from ftdb.reviews import add_review as add_review  # the dashboard's one review write

from .downsample import DEFAULT_POINTS, minmax

# The queries about runs live in run_queries; data.py and the views read them as queries.X.
from .run_queries import RUN_SERIES_KEYS as RUN_SERIES_KEYS
from .run_queries import _frame
from .run_queries import estimates_across as estimates_across
from .run_queries import faired_curve as faired_curve
from .run_queries import maneuver_runs as maneuver_runs
from .run_queries import pair_series as pair_series
from .run_queries import parameters as parameters
from .run_queries import polar_curve as polar_curve
from .run_queries import polar_points as polar_points
from .run_queries import polars as polars
from .run_queries import predicted_curve as predicted_curve
from .run_queries import run_detail as run_detail
from .run_queries import run_kinds as run_kinds
from .run_queries import run_series as run_series
from .run_queries import runs as runs
from .run_queries import series_pairs as series_pairs
from .run_queries import split_run_series as split_run_series

VERDICTS = REVIEW_VERDICTS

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
    maneuver_id: int | None = None,
    verdicts: Sequence[str] | None = None,
    names: Sequence[str] | None = None,
    limit: int | None = 2000,
) -> pd.DataFrame:
    """Check results (newest first), optionally of one record or maneuver, some verdicts or
    check names."""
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
    if maneuver_id is not None:
        q = q.where(CheckResult.maneuver_id == maneuver_id)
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


def record_flight(cat: Catalog, record_id: int) -> int | None:
    """The flight id of a record, None when there is no such record."""
    with cat.session() as s:
        return s.scalar(select(Record.flight_id).where(Record.id == record_id))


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
            TestPoint.campaign_id,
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
