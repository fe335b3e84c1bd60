"""Test matrices: import planned test points, match flown maneuvers to them, report coverage.

A maneuver satisfies a test point when its type is the point's maneuver type, its flight
condition is within the point's tolerances (altitude, and Mach or CAS) and its configuration
matches every key the point names. Each maneuver goes to the closest such point (distance in
units of tolerance). Coverage status of a point:

- ``planned``: no maneuver matched;
- ``accepted``: a matched maneuver was used by an analysis run whose latest review is accepted;
- ``repeat``: every matched maneuver has quality below the threshold, or every run using them
  was rejected (and none accepted);
- ``flown``: otherwise.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from sqlalchemy import (
    Connection,
    Row,
    Select,
    Text,
    bindparam,
    case,
    cast,
    func,
    null,
    select,
    update,
)

from ftdb.catalog import Catalog, RequestError, superseded_records
from ftdb.guards import CONFIG_VALUES, unknown
from ftdb.models import (
    Aircraft,
    Campaign,
    Configuration,
    Maneuver,
    Review,
    RunInput,
    TestPoint,
)
from ftdb.vocab import MANEUVER_TYPES

QUALITY_THRESHOLD = 0.5
TP_NUMERIC = ("altitude", "altitude_tol", "mach", "mach_tol", "vcas", "vcas_tol")
CONFIG_COLUMNS = {
    "flaps": "flaps_deg",
    "flaps_deg": "flaps_deg",
    "gear": "gear",
    "speed_brake": "speed_brake",
    "slats": "slats",
    "stores": "stores",
    "control_law": "control_law",
    "name": "name",
}


def read_matrix(path: str | Path) -> list[dict[str, Any]]:
    """Read a test matrix from CSV (one row per point) or TOML (``[[points]]`` tables).

    Columns/keys: name, maneuver_type, altitude [m], altitude_tol, mach, mach_tol, vcas [m/s],
    vcas_tol, priority, notes, input_design (id), and ``config.KEY`` columns (CSV) or a
    ``config`` table (TOML) with configuration labels such as flaps, gear.
    """
    path = Path(path)
    if not path.is_file():
        raise RequestError(f"{path}: no such file")
    if path.suffix.lower() == ".toml":
        with path.open("rb") as fh:
            data = tomllib.load(fh)
        points = data.get("points", [])
        return [dict(p) for p in points]
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for i, row in enumerate(rows, start=2):
        point: dict[str, Any] = {"config": {}}
        for key, value in row.items():
            if key is None or value is None or value.strip() == "":
                continue
            key = key.strip()
            if key.startswith("config."):
                point["config"][key[7:]] = value.strip()
            else:
                point[key] = value.strip()
        point["_line"] = i
        out.append(point)
    return out


def _point_from(raw: Mapping[str, Any], where: str) -> dict[str, Any]:
    if not raw.get("name"):
        raise RequestError(f"{where}: test point has no name")
    mtype = raw.get("maneuver_type")
    if mtype not in MANEUVER_TYPES:
        raise RequestError(f"{where}: " + unknown("maneuver_type", mtype, MANEUVER_TYPES))
    out: dict[str, Any] = {"name": str(raw["name"]), "maneuver_type": mtype}
    for key in TP_NUMERIC:
        if raw.get(key) not in (None, ""):
            try:
                out[key] = float(raw[key])
            except (TypeError, ValueError) as exc:
                raise RequestError(f"{where}: {key}={raw[key]!r} is not a number") from exc
    if "altitude" not in out:
        raise RequestError(f"{where}: test point {out['name']!r} has no altitude")
    if out.get("mach") is None and out.get("vcas") is None:
        raise RequestError(f"{where}: test point {out['name']!r} needs mach or vcas")
    out["configuration"] = {str(k): str(v) for k, v in dict(raw.get("config", {})).items()}
    for key, value in out["configuration"].items():
        if key not in CONFIG_COLUMNS:
            raise RequestError(f"{where}: " + unknown("configuration key", key, CONFIG_COLUMNS))
        if key in CONFIG_VALUES and value not in CONFIG_VALUES[key]:
            raise RequestError(f"{where}: " + unknown(f"{key}", value, CONFIG_VALUES[key]))
    if raw.get("priority") not in (None, ""):
        out["priority"] = int(raw["priority"])
    if raw.get("notes"):
        out["notes"] = str(raw["notes"])
    if raw.get("input_design") not in (None, ""):
        out["input_design_id"] = int(raw["input_design"])
    return out


def import_matrix(
    catalog: Catalog,
    campaign: str,
    points: Iterable[Mapping[str, Any]],
    *,
    aircraft: str | None = None,
    description: str = "",
    source: str = "matrix",
) -> int:
    """Create (or extend) a campaign with test points; returns the campaign id. All or nothing."""
    parsed = [_point_from(p, f"{source}:{p.get('_line', i + 1)}") for i, p in enumerate(points)]
    names = [p["name"] for p in parsed]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise RequestError(f"{source}: duplicate test point names {sorted(dup)}")
    with catalog.session() as s:
        camp = s.scalar(select(Campaign).where(Campaign.name == campaign))
        ac_id = catalog.aircraft(s, aircraft).id if aircraft else None
        if camp is None:
            camp = Campaign(name=campaign, aircraft_id=ac_id, description=description)
            s.add(camp)
            s.flush()
        elif ac_id is not None:
            camp.aircraft_id = ac_id
        existing = {tp.name: tp for tp in camp.test_points}
        for p in parsed:
            tp = existing.get(p["name"]) or TestPoint(campaign_id=camp.id, name=p["name"])
            for key, value in p.items():
                setattr(tp, key, value)
            s.add(tp)
        return camp.id


def import_matrix_file(
    catalog: Catalog, campaign: str, path: str | Path, *, aircraft: str | None = None
) -> int:
    """Import a CSV or TOML test matrix file into a campaign."""
    return import_matrix(catalog, campaign, read_matrix(path), aircraft=aircraft, source=str(path))


def _config_matches(wanted: Mapping[str, str], cfg: Configuration | None) -> bool:
    if not wanted:
        return True
    if cfg is None:
        return False
    for key, value in wanted.items():
        have = getattr(cfg, CONFIG_COLUMNS[key])
        if isinstance(have, float):
            try:
                if abs(have - float(value)) > 1e-9:
                    return False
            except ValueError:
                return False
        elif str(have) != str(value):
            return False
    return True


def _distance(tp: TestPoint, cond: Maneuver) -> float | None:
    """Distance in tolerance units, or None when outside tolerance / condition unknown."""
    if cond.altitude is None:
        return None
    d_alt = (cond.altitude - tp.altitude) / (tp.altitude_tol or 1.0)
    if tp.mach is not None:
        if cond.mach is None:
            return None
        d_spd = (cond.mach - tp.mach) / (tp.mach_tol or 0.02)
    else:
        if cond.vcas is None or tp.vcas is None:
            return None
        d_spd = (cond.vcas - tp.vcas) / (tp.vcas_tol or 2.5)
    if abs(d_alt) > 1.0 or abs(d_spd) > 1.0:
        return None
    return math.hypot(d_alt, d_spd)


def _campaign(s: Any, name_or_id: str | int) -> Campaign:
    q = select(Campaign)
    key = str(name_or_id)
    camp = s.scalar(
        q.where(Campaign.id == int(key)) if key.isdigit() else q.where(Campaign.name == key)
    )
    if camp is None:
        raise RequestError(f"no campaign {name_or_id!r}")
    return camp


def match(catalog: Catalog, campaign: str | int) -> dict[int, int | None]:
    """Assign each maneuver of the campaign's aircraft to its closest test point within
    tolerance (or none); returns {maneuver id: test point id or None} for the candidates."""
    with catalog.session() as s:
        camp = _campaign(s, campaign)
        tps = list(camp.test_points)
        types = {tp.maneuver_type for tp in tps}
        q = (
            select(Maneuver, Configuration)
            .outerjoin(Configuration, Configuration.id == Maneuver.configuration_id)
            .where(Maneuver.type.in_(types))
        )
        if camp.aircraft_id is not None:
            q = q.where(Maneuver.aircraft_id == camp.aircraft_id)
        tp_ids = [tp.id for tp in tps]
        # maneuvers of superseded record versions match nothing (and lose a former match)
        q = q.where(Maneuver.record_id.not_in(superseded_records()))
        s.execute(
            update(Maneuver)
            .where(
                Maneuver.test_point_id.in_(tp_ids),
                Maneuver.record_id.in_(superseded_records()),
            )
            .values(test_point_id=None)
        )
        result: dict[int, int | None] = {}
        for m, cfg in s.execute(q).tuples():
            best: tuple[float, int] | None = None
            for tp in tps:
                if tp.maneuver_type != m.type or not _config_matches(tp.configuration, cfg):
                    continue
                d = _distance(tp, m)
                if d is not None and (best is None or d < best[0]):
                    best = (d, tp.id)
            new = best[1] if best else None
            if m.test_point_id in tp_ids or new is not None:
                result[m.id] = new
        for mid, tpid in result.items():
            s.execute(update(Maneuver).where(Maneuver.id == mid).values(test_point_id=tpid))
        return result


def coverage(
    catalog: Catalog,
    campaign: str | int,
    *,
    quality_threshold: float = QUALITY_THRESHOLD,
    configuration: bool = True,
) -> list[dict[str, Any]]:
    """One row per test point: target, matched maneuvers, best quality, runs, status.

    Two Core queries: the campaign, then one row per test point with its maneuver and run
    aggregates computed in SQL. ``configuration=False`` leaves the test points' configuration
    labels out of the rows (``None``) and skips decoding them.
    """
    with catalog.engine.connect() as conn:
        camp_id, camp_name, ac_name = _campaign_row(conn, campaign)
        rows = conn.execute(_statement("coverage", configuration), {"campaign_id": camp_id}).all()
    configs: list[Any] = [None] * len(rows)
    if configuration and rows:
        # one decode of a JSON array instead of one per row (SQLite and PostgreSQL give text)
        configs = json.loads("[" + ",".join(r[7] or "null" for r in rows) + "]")
    out = []
    for r, cfg in zip(rows, configs, strict=True):
        tp_id, name, mtype, alt, mach, vcas, design, _, n_m, n_q, q_max, m_ids = r[:12]
        n_runs, n_acc, n_rej, run_ids = r[12:]
        if not n_m:
            status = "planned"
        elif n_acc:
            status = "accepted"
        elif (n_q == n_m and q_max < quality_threshold) or (n_runs and n_rej == n_runs):
            status = "repeat"
        else:
            status = "flown"
        out.append(
            {
                "test_point_id": tp_id,
                "campaign": camp_name,
                "aircraft": ac_name,
                "name": name,
                "maneuver_type": mtype,
                "altitude": alt,
                "mach": mach,
                "vcas": vcas,
                "configuration": cfg,
                "input_design_id": design,
                "maneuvers": _ids(m_ids),
                "best_quality": q_max,
                "runs": _ids(run_ids),
                "status": status,
            }
        )
    return out


_STATEMENTS: dict[tuple[str, bool], Select[Any]] = {}


def _statement(kind: str, flag: bool) -> Select[Any]:
    """Build each coverage statement once (bound parameters; SQLAlchemy caches the SQL)."""
    key = (kind, flag)
    if key not in _STATEMENTS:
        _STATEMENTS[key] = _campaign_stmt(flag) if kind == "campaign" else _coverage_stmt(flag)
    return _STATEMENTS[key]


def _campaign_stmt(by_id: bool) -> Select[Any]:
    """Campaign id, name and aircraft name, by id or by name (parameter ``key``)."""
    c, a = Campaign.__table__, Aircraft.__table__
    key = bindparam("key")
    return (
        select(c.c.id, c.c.name, a.c.name)
        .select_from(c.outerjoin(a, a.c.id == c.c.aircraft_id))
        .where(c.c.id == key if by_id else c.c.name == key)
    )


def _coverage_stmt(with_configuration: bool) -> Select[Any]:
    """One row per test point of campaign ``campaign_id`` (ordered by id): the point, its
    configuration as JSON text (or NULL), then over its matched maneuvers the count, the count
    with a quality, the best quality and the ids; over the runs that used them the count, the
    counts whose latest run-level review is accepted / rejected or repeat, and the run ids."""
    tp, m = TestPoint.__table__, Maneuver.__table__
    ri, rv = RunInput.__table__, Review.__table__
    cid = bindparam("campaign_id")
    # IN (subquery) lets SQLite and PostgreSQL start from ix_maneuvers_test_point.
    in_campaign = m.c.test_point_id.in_(select(tp.c.id).where(tp.c.campaign_id == cid)) & (
        m.c.record_id.not_in(superseded_records())  # superseded versions do not count
    )
    m_agg = (
        select(
            m.c.test_point_id.label("tp_id"),
            func.count(m.c.id).label("n"),
            func.count(m.c.quality).label("n_q"),
            func.max(m.c.quality).label("q_max"),
            func.aggregate_strings(cast(m.c.id, Text), ",").label("ids"),
        )
        .where(in_campaign)
        .group_by(m.c.test_point_id)
        .subquery("m_agg")
    )
    latest = (  # the latest run-level review of the run (reviews by ix_reviews_run)
        select(rv.c.verdict)
        .where(rv.c.run_id == ri.c.run_id, rv.c.estimate_id.is_(None))
        .order_by(rv.c.id.desc())
        .limit(1)
        .scalar_subquery()
    )
    pairs = (  # distinct (test point, run); run_inputs looked up by maneuver
        select(m.c.test_point_id.label("tp_id"), ri.c.run_id, latest.label("verdict"))
        .select_from(ri.join(m, m.c.id == ri.c.maneuver_id))
        .where(in_campaign)
        .distinct()
        .subquery("pairs")
    )
    rejected = pairs.c.verdict.in_(("rejected", "repeat"))
    r_agg = (
        select(
            pairs.c.tp_id,
            func.count().label("n"),
            func.sum(case((pairs.c.verdict == "accepted", 1), else_=0)).label("n_acc"),
            func.sum(case((rejected, 1), else_=0)).label("n_rej"),
            func.aggregate_strings(cast(pairs.c.run_id, Text), ",").label("ids"),
        )
        .group_by(pairs.c.tp_id)
        .subquery("r_agg")
    )
    cfg = cast(tp.c.configuration, Text) if with_configuration else null()
    joined = tp.outerjoin(m_agg, m_agg.c.tp_id == tp.c.id).outerjoin(
        r_agg, r_agg.c.tp_id == tp.c.id
    )
    return (
        select(
            tp.c.id,
            tp.c.name,
            tp.c.maneuver_type,
            tp.c.altitude,
            tp.c.mach,
            tp.c.vcas,
            tp.c.input_design_id,
            cfg,
            m_agg.c.n,
            m_agg.c.n_q,
            m_agg.c.q_max,
            m_agg.c.ids,
            r_agg.c.n,
            r_agg.c.n_acc,
            r_agg.c.n_rej,
            r_agg.c.ids,
        )
        .select_from(joined)
        .where(tp.c.campaign_id == cid)
        .order_by(tp.c.id)
    )


def _campaign_row(conn: Connection, campaign: str | int) -> Row[Any]:
    """(id, name, aircraft name) of a campaign given by name or id."""
    key = str(campaign)
    by_id = key.isdigit()
    row = conn.execute(_statement("campaign", by_id), {"key": int(key) if by_id else key}).first()
    if row is None:
        raise RequestError(f"no campaign {campaign!r}")
    return row


def explain_coverage(catalog: Catalog, campaign: str | int) -> str:
    """The database's plan of the coverage query (EXPLAIN QUERY PLAN / EXPLAIN)."""
    sqlite = catalog.engine.dialect.name == "sqlite"
    with catalog.engine.connect() as conn:
        camp_id = _campaign_row(conn, campaign)[0]
        stmt = _statement("coverage", True).params(campaign_id=camp_id)
        compiled = stmt.compile(conn, compile_kwargs={"literal_binds": True})
        # literal_binds leaves the aggregate separators as parameters
        params = {k: v for k, v in compiled.params.items() if k.startswith("aggregate_strings")}
        prefix = "EXPLAIN QUERY PLAN " if sqlite else "EXPLAIN "
        args = tuple(params.values()) if sqlite else params
        rows = conn.exec_driver_sql(prefix + str(compiled), args).all()
    return "\n".join(" ".join(str(c) for c in r) for r in rows)


def _ids(joined: str | None) -> list[int]:
    """Sorted ids from a comma-joined aggregate (empty for NULL)."""
    return sorted(map(int, joined.split(","))) if joined else []


def coverage_summary(rows: Iterable[Mapping[str, Any]]) -> dict[str, int]:
    """Counts of test points per status."""
    out = {"planned": 0, "flown": 0, "accepted": 0, "repeat": 0}
    for r in rows:
        out[r["status"]] += 1
    return out


def list_campaigns(catalog: Catalog) -> list[dict[str, Any]]:
    """Campaigns with their aircraft and point counts."""
    with catalog.session() as s:
        out = []
        for camp in s.scalars(select(Campaign).order_by(Campaign.id)):
            ac = s.get(Aircraft, camp.aircraft_id) if camp.aircraft_id else None
            out.append(
                {
                    "id": camp.id,
                    "name": camp.name,
                    "aircraft": ac.name if ac else None,
                    "test_points": len(camp.test_points),
                    "description": camp.description,
                }
            )
        return out
