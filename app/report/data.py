"""Collect what a flight or campaign report shows, as one plain snapshot (JSON-able dict).

Everything is read through ftdb's catalog API and schema; nothing here renders. Values are
SI as stored (the renderer converts for display and says so). Sections: ``flights``,
``maneuvers``, ``checks``, ``runs``, ``estimates``, ``polars``, ``coverage``, ``handling``,
``reviews``.
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Iterable, Sequence
from typing import Any

from sqlalchemy import func, or_, select

from ftdb import __version__
from ftdb.catalog import Catalog, RequestError
from ftdb.models import (
    Aircraft,
    AnalysisRun,
    Campaign,
    CheckResult,
    Configuration,
    DragPolar,
    Estimate,
    Flight,
    Maneuver,
    Record,
    RunInput,
    TestPoint,
)
from ftdb.reviews import list_reviews
from ftdb.runs import run_rows

#: Parameter name prefixes of the lateral-directional axis (the rest of a derivatives run is
#: longitudinal); polar runs form their own axis.
LATERAL = ("CY", "Cl", "Cn")

#: Figures of a check result shown in the report (scalars only, at most this many).
MAX_FIGURES = 8


def _num(v: Any) -> float | None:
    """A finite float, else None (JSON has no NaN)."""
    if v is None or isinstance(v, bool):
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _iso(v: Any) -> str | None:
    """A date as ``YYYY-MM-DD``; a time as UTC ``YYYY-MM-DD HH:MM:SS`` (the catalog stores UTC:
    naive on SQLite, aware on PostgreSQL)."""
    if isinstance(v, dt.datetime):
        if v.tzinfo is not None:
            v = v.astimezone(dt.UTC).replace(tzinfo=None)
        return v.replace(microsecond=0).isoformat(sep=" ")
    return v.isoformat() if isinstance(v, dt.date) else None


def listed(meta: dict[str, Any] | None) -> list[str]:
    """The configuration names a flight's sidecar listed."""
    names = (meta or {}).get("configurations") or []
    return [str(n) for n in names] if isinstance(names, list) else []


def axis_of(kind: str, parameter: str) -> str:
    """The axis an estimate belongs to: ``polar``, ``lateral-directional`` or
    ``longitudinal``."""
    if kind == "polar":
        return "polar"
    return "lateral-directional" if parameter.startswith(LATERAL) else "longitudinal"


def predicted_value(predicted: dict[str, Any], kind: str, parameter: str) -> float | None:
    """The aircraft file's predicted value of an estimate (a number), or None."""
    if kind == "polar":
        polar = predicted.get("polar") or {}
        return _num(polar.get({"CD0": "cd0"}.get(parameter, parameter)))
    value = predicted.get(parameter)
    return _num(value) if isinstance(value, int | float) else None


# -- entry points ------------------------------------------------------------------------------
def find_flight(cat: Catalog, flight: str) -> int:
    """The id of the flight named by sortie (or id); a RequestError listing the sorties when
    none or several match."""
    with cat.session() as s:
        q = select(Flight.id).where(Flight.sortie == flight)
        ids = list(s.scalars(q))
        if not ids and flight.isdigit():
            ids = list(s.scalars(select(Flight.id).where(Flight.id == int(flight))))
        if len(ids) == 1:
            return int(ids[0])
        known = sorted(s.scalars(select(Flight.sortie)))
    if ids:
        raise RequestError(f"flight {flight!r} names {len(ids)} flights: give its id")
    raise RequestError(
        f"no flight {flight!r}; known sorties: {', '.join(known) or 'none (ingest first)'}"
    )


def find_campaign(cat: Catalog, campaign: str) -> int:
    """The id of the campaign named (or numbered) ``campaign``; a RequestError listing them."""
    with cat.session() as s:
        ids = list(s.scalars(select(Campaign.id).where(Campaign.name == campaign)))
        if not ids and campaign.isdigit():
            ids = list(s.scalars(select(Campaign.id).where(Campaign.id == int(campaign))))
        if ids:
            return int(ids[0])
        known = sorted(s.scalars(select(Campaign.name)))
    raise RequestError(
        f"no campaign {campaign!r}; known: {', '.join(known) or 'none (ftdb testpoints import)'}"
    )


def flight_snapshot(cat: Catalog, flight: str) -> dict[str, Any]:
    """The report of one flight (sortie or id): its maneuvers, checks, runs, the coverage of
    the campaigns its maneuvers fly test points of."""
    fid = find_flight(cat, flight)
    with cat.session() as s:
        f = s.get(Flight, fid)
        camps = s.scalars(
            select(TestPoint.campaign_id)
            .join(Maneuver, Maneuver.test_point_id == TestPoint.id)
            .where(Maneuver.flight_id == fid)
            .distinct()
        ).all()
        camp_ids = sorted({*camps, *([f.campaign_id] if f.campaign_id else [])})
        sortie = f.sortie
    return _snapshot(cat, "flight", sortie, [fid], camp_ids)


def campaign_snapshot(cat: Catalog, campaign: str) -> dict[str, Any]:
    """The report of one campaign: its coverage and every flight that flew its test points
    (or is filed under it)."""
    cid = find_campaign(cat, campaign)
    with cat.session() as s:
        name = s.get(Campaign, cid).name
        fids = s.scalars(
            select(Flight.id)
            .outerjoin(Maneuver, Maneuver.flight_id == Flight.id)
            .outerjoin(TestPoint, TestPoint.id == Maneuver.test_point_id)
            .where(or_(Flight.campaign_id == cid, TestPoint.campaign_id == cid))
            .distinct()
            .order_by(Flight.id)
        ).all()
    return _snapshot(cat, "campaign", name, list(fids), [cid])


def _snapshot(
    cat: Catalog, kind: str, name: str, flight_ids: Sequence[int], campaign_ids: Sequence[int]
) -> dict[str, Any]:
    from ftdb.testpoints import coverage, coverage_summary

    with cat.session() as s:
        flights, aircraft = _flights(s, flight_ids)
        maneuvers = _maneuvers(s, flight_ids)
        man_ids = [m["id"] for m in maneuvers]
        runs = _runs(s, man_ids)
        run_ids = [r["id"] for r in runs]
        predicted = {a["id"]: a.pop("predicted") for a in aircraft}
        estimates = _estimates(s, runs, predicted)
        checks = _checks(s, flight_ids)
        handling = _handling(s, run_ids)
        reviews = [
            {**r, "run_id": rid, "created_at": _iso(r["created_at"])}
            for rid in run_ids
            for r in list_reviews(s, rid)
        ]
    polars = _polars(cat, run_ids)
    cov = []
    for cid in campaign_ids:
        rows = coverage(cat, cid)
        camp = rows[0]["campaign"] if rows else str(cid)
        cov.append({"campaign": camp, "rows": rows, "summary": coverage_summary(rows)})
    return {
        "kind": kind,
        "name": name,
        "title": f"{kind.capitalize()} {name}",
        "generated_at": dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat(),
        "ftdb_version": __version__,
        "user": cat.user,
        "aircraft": aircraft,
        "flights": flights,
        "maneuvers": maneuvers,
        "checks": checks,
        "runs": runs,
        "estimates": estimates,
        "polars": polars,
        "coverage": cov,
        "handling": handling,
        "reviews": reviews,
    }


# -- sections ----------------------------------------------------------------------------------
def _flights(s: Any, ids: Sequence[int]) -> tuple[list[dict], list[dict]]:
    rows = s.scalars(select(Flight).where(Flight.id.in_(ids)).order_by(Flight.id)).all()
    ac_ids = sorted({f.aircraft_id for f in rows})
    acs = {a.id: a for a in s.scalars(select(Aircraft).where(Aircraft.id.in_(ac_ids)))}
    dur = dict(
        s.execute(
            select(Record.flight_id, func.sum(Record.duration))
            .where(Record.flight_id.in_(ids))
            .group_by(Record.flight_id)
        ).all()
    )
    n_rec = dict(
        s.execute(
            select(Record.flight_id, func.count())
            .where(Record.flight_id.in_(ids))
            .group_by(Record.flight_id)
        ).all()
    )
    cfgs = s.execute(
        select(Maneuver.flight_id, Configuration.name)
        .join(Configuration, Configuration.id == Maneuver.configuration_id)
        .where(Maneuver.flight_id.in_(ids))
        .distinct()
    ).tuples()
    flown: dict[int, set[str]] = {}
    for fid, name in cfgs:
        flown.setdefault(fid, set()).add(name)
    flights = [
        {
            "id": f.id,
            "sortie": f.sortie,
            "aircraft": acs[f.aircraft_id].name,
            "date": _iso(f.date),
            "crew": f.crew,
            "notes": f.notes,
            "configurations": sorted(flown.get(f.id, set()) | set(listed(f.meta))),
            "duration_s": _num(dur.get(f.id)),
            "records": int(n_rec.get(f.id, 0)),
        }
        for f in rows
    ]
    aircraft = [
        {"id": a.id, "name": a.name, "type": a.type, "registration": a.registration,
         "hq_class": a.hq_class, "predicted": dict(a.predicted or {})}
        for a in acs.values()
    ]  # fmt: skip
    return flights, aircraft


def _maneuvers(s: Any, flight_ids: Sequence[int]) -> list[dict[str, Any]]:
    q = (
        select(Maneuver, Flight.sortie, Configuration.name, TestPoint.name)
        .join(Flight, Flight.id == Maneuver.flight_id)
        .outerjoin(Configuration, Configuration.id == Maneuver.configuration_id)
        .outerjoin(TestPoint, TestPoint.id == Maneuver.test_point_id)
        .where(Maneuver.flight_id.in_(flight_ids))
        .order_by(Maneuver.flight_id, Maneuver.t_start, Maneuver.id)
    )
    return [
        {
            "id": m.id,
            "flight": sortie,
            "name": m.name,
            "type": m.type,
            "axis": m.axis,
            "t_start": _num(m.t_start),
            "t_end": _num(m.t_end),
            "mach": _num(m.mach),
            "altitude": _num(m.altitude),
            "vcas": _num(m.vcas),
            "quality": _num(m.quality),
            "quality_flags": [str(x) for x in (m.quality_flags or [])],
            "configuration": cfg,
            "test_point": tp,
            "notes": m.notes,
        }
        for m, sortie, cfg, tp in s.execute(q).tuples()
    ]


def _scalar_figures(figures: dict[str, Any] | None) -> dict[str, Any]:
    """Up to :data:`MAX_FIGURES` scalar figures of a check (numbers and short strings, by
    name), or a compatibility check's estimated parameters with their standard errors."""
    out: dict[str, Any] = {}
    params = (figures or {}).get("parameters")
    if isinstance(params, list):  # a compatibility check: its estimated biases and factors
        free = [p for p in params if isinstance(p, dict) and p.get("free")]
        for p in free[:MAX_FIGURES]:
            value, se = _num(p.get("value")), _num(p.get("std_error"))
            if value is not None:
                se_text = f" ± {se:.2g}" if se is not None else ""
                out[str(p.get("name"))] = f"{value:.4g}{se_text} {p.get('unit') or ''}".strip()
        return out
    for k, v in sorted((figures or {}).items()):  # JSON objects keep no order on PostgreSQL
        if len(out) >= MAX_FIGURES:
            break
        if isinstance(v, bool) or v is None:
            continue
        if isinstance(v, int | float):
            if (f := _num(v)) is not None:
                out[k] = f
        elif isinstance(v, str) and len(v) <= 40 and k != "store_path":
            out[k] = v
    return out


def _checks(s: Any, flight_ids: Sequence[int]) -> dict[str, Any]:
    """Verdict counts per check, and every check that did not pass or is a compatibility
    check (with its scalar figures)."""
    base = (
        select(CheckResult, Record.source_name)
        .join(Record, Record.id == CheckResult.record_id)
        .where(Record.flight_id.in_(flight_ids))
    )
    counts = s.execute(
        select(CheckResult.name, CheckResult.verdict, func.count())
        .join(Record, Record.id == CheckResult.record_id)
        .where(Record.flight_id.in_(flight_ids))
        .group_by(CheckResult.name, CheckResult.verdict)
        .order_by(CheckResult.name, CheckResult.verdict)
    ).tuples()
    shown = base.where(
        or_(CheckResult.verdict != "pass", CheckResult.name == "compatibility")
    ).order_by(CheckResult.record_id, CheckResult.maneuver_id.is_(None),  # nulls last on
               CheckResult.maneuver_id, CheckResult.id)  # every backend  # fmt: skip
    items = [
        {
            "id": c.id,
            "record": src,
            "maneuver_id": c.maneuver_id,
            "name": c.name,
            "channel": c.channel,
            "verdict": c.verdict,
            "message": c.message or "",
            "figures": _scalar_figures(c.figures),
        }
        for c, src in s.execute(shown).tuples()
    ]
    return {"counts": [{"name": n, "verdict": v, "n": int(k)} for n, v, k in counts],
            "items": items}  # fmt: skip


#: A report's run row (``ftdb.runs.run_rows``: the maneuver ids of its inputs, its review).
RUN_FIELDS = ("id", "kind", "method", "model", "status", "error", "aircraft_id", "maneuvers",
              "review", "created_by", "started_at")  # fmt: skip


def _runs(s: Any, man_ids: Sequence[int]) -> list[dict[str, Any]]:
    """The analysis runs that used any of the maneuvers, with their inputs and review."""
    if not man_ids:
        return []
    ids = s.scalars(
        select(RunInput.run_id).where(RunInput.maneuver_id.in_(man_ids)).distinct()
    ).all()
    runs = s.scalars(
        select(AnalysisRun).where(AnalysisRun.id.in_(ids)).order_by(AnalysisRun.id)
    ).all()
    rows = run_rows(s, runs, RUN_FIELDS, maneuver_ids=True, unreviewed="")
    for row in rows:
        row["started_at"] = _iso(row["started_at"])
    return rows


def _estimates(
    s: Any, runs: Iterable[dict[str, Any]], predicted: dict[int, dict[str, Any]]
) -> list[dict[str, Any]]:
    """Estimates of the finished runs with the predicted value and the difference in SEs."""
    by_id = {r["id"]: r for r in runs if r["status"] in ("done", "warn")}
    if not by_id:
        return []
    q = (
        select(Estimate)
        .where(Estimate.run_id.in_(list(by_id)))
        .order_by(Estimate.run_id, Estimate.id)
    )
    out = []
    for e in s.scalars(q):
        run = by_id[e.run_id]
        pred = predicted_value(predicted.get(run["aircraft_id"], {}), run["kind"], e.parameter)
        value, se = _num(e.value), _num(e.std_error)
        z = (value - pred) / se if None not in (value, se, pred) and se > 0 else None
        out.append(
            {
                "run_id": e.run_id,
                "estimate_id": e.id,
                "kind": run["kind"],
                "axis": axis_of(run["kind"], e.parameter),
                "parameter": e.parameter,
                "value": value,
                "std_error": se,
                "unit": e.unit,
                "predicted": pred,
                "z": z,
                "maneuver_id": e.maneuver_id or (run["maneuvers"] or [None])[0],
                "review": run["review"],
            }
        )
    return out


def _handling(s: Any, run_ids: Sequence[int]) -> list[dict[str, Any]]:
    """Modes and MIL-F-8785C levels stored on the runs (``result["modes"]``)."""
    out = []
    runs = s.scalars(
        select(AnalysisRun).where(AnalysisRun.id.in_(list(run_ids))).order_by(AnalysisRun.id)
    )
    for r in runs:
        modes = (r.result or {}).get("modes") or {}
        levels = modes.get("levels") or {}
        if not levels:
            continue
        for key, mode in sorted(modes.items()):
            if not isinstance(mode, dict) or key == "levels":
                continue
            out.append(
                {
                    "run_id": r.id,
                    "model": r.model,
                    "hq_class": modes.get("hq_class"),
                    "category": modes.get("category"),
                    "mode": key,
                    "omega_n": _num(mode.get("omega_n")),
                    "zeta": _num(mode.get("zeta")),
                    "time_constant": _num(mode.get("time_constant")),
                    "levels": {k: int(v) for k, v in levels.items() if _num(v) is not None},
                    "cap": _num(modes.get("cap")),
                }
            )
    return out


def _polars(cat: Catalog, run_ids: Sequence[int]) -> list[dict[str, Any]]:
    """The drag polars of the runs, one per Mach band, with their CL-CD points."""
    from app.dashboard.run_queries import polar_points

    with cat.session() as s:
        rows = s.scalars(
            select(DragPolar)
            .where(DragPolar.run_id.in_(list(run_ids)))
            .order_by(DragPolar.run_id, DragPolar.id)
        ).all()
        bands: dict[int, int] = {}
        out = []
        for p in rows:
            band = bands[p.run_id] = bands.get(p.run_id, -1) + 1  # band order = row order
            out.append(
                {
                    "run_id": p.run_id,
                    "band": band,
                    "mach_low": _num(p.mach_low),
                    "mach_high": _num(p.mach_high),
                    "cd0": _num(p.cd0),
                    "cd0_se": _num(p.cd0_se),
                    "k": _num(p.k),
                    "k_se": _num(p.k_se),
                    "oswald_e": _num(p.oswald_e),
                    "ld_max": _num(p.ld_max),
                    "n_points": int(p.n_points or 0),
                    "cov_cd0_k": _num((p.details or {}).get("cov_cd0_k")) or 0.0,
                    "cl_min": _num((p.details or {}).get("cl_min")),
                    "cl_max": _num((p.details or {}).get("cl_max")),
                    "points_path": p.points_path,
                }
            )
    for b in out:
        pts = polar_points(
            cat, b.pop("points_path"), band=b["band"], mach_range=(b["mach_low"], b["mach_high"])
        )
        b["points"] = (
            None
            if pts is None
            else {"CL": [float(v) for v in pts["CL"]], "CD": [float(v) for v in pts["CD"]]}
        )
    return out
