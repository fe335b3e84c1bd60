"""A large synthetic catalog for the query and dashboard benchmarks.

``build(url, n_flights=1000, n_maneuvers=100_000)`` migrates an empty database to head and
bulk-inserts aircraft, configurations, flights, one record per flight, maneuvers with flight
conditions spread over the envelope, a 500-point campaign (matched), and derivative runs with
estimates and reviews for a fraction of the maneuvers. No time histories are written.
"""

from __future__ import annotations

from datetime import UTC, date, datetime, timedelta

import numpy as np
from sqlalchemy import insert, select

from ftdb import migrate
from ftdb.catalog import Catalog
from ftdb.db import make_engine
from ftdb.models import (
    Aircraft,
    AnalysisRun,
    Campaign,
    Configuration,
    Estimate,
    Flight,
    Maneuver,
    Record,
    Review,
    RunInput,
    TestPoint,
    User,
)
from ftdb.settings import load_settings

TYPES = (
    "short_period",
    "dutch_roll",
    "aileron_roll",
    "phugoid",
    "roller_coaster",
    "windup_turn",
    "slowdown",
    "multisine",
)
CONFIGS = (("clean", 0.0, "up"), ("takeoff", 15.0, "down"), ("landing", 30.0, "down"))


def _batched(conn, table, rows, size=20_000):
    for i in range(0, len(rows), size):
        conn.execute(insert(table), rows[i : i + size])


def build(
    url: str,
    *,
    n_flights: int = 1000,
    n_maneuvers: int = 100_000,
    n_points: int = 500,
    run_fraction: float = 0.05,
    seed: int = 0,
) -> dict[str, int]:
    """Fill an empty catalog at ``url``; returns counts of what was written."""
    rng = np.random.default_rng(seed)
    engine = make_engine(url)
    migrate.upgrade(engine)
    now = datetime.now(UTC)
    with engine.begin() as conn:
        aircraft = []
        for i, (name, s, b, c) in enumerate(
            (("bench-light", 16.2, 10.9, 1.49), ("bench-jet", 21.5, 10.8, 2.1))
        ):
            conn.execute(
                insert(Aircraft),
                [
                    {
                        "id": i + 1,
                        "name": name,
                        "s_ref": s,
                        "b_ref": b,
                        "c_ref": c,
                        "type": "synthetic",
                        "registration": "",
                        "hq_class": "I",
                        "sign_convention": {},
                        "thrust": {},
                        "definition": {},
                        "predicted": {"CLa": 5.0, "Cma": -0.8, "Cmq": -12.0, "Cnb": 0.07},
                        "created_at": now,
                    }
                ],
            )
            aircraft.append(i + 1)
        cfg_rows, cfg_of = [], {}
        for a in aircraft:
            for j, (name, flaps, gear) in enumerate(CONFIGS):
                cid = (a - 1) * len(CONFIGS) + j + 1
                cfg_rows.append(
                    {
                        "id": cid,
                        "aircraft_id": a,
                        "name": name,
                        "flaps_deg": flaps,
                        "gear": gear,
                        "slats": "retracted",
                        "speed_brake": "retracted",
                        "stores": "none",
                        "control_law": "direct",
                        "mass": 1000.0,
                        "extra": {},
                    }
                )
                cfg_of.setdefault(a, []).append(cid)
        _batched(conn, Configuration.__table__, cfg_rows)
        fl_ac = rng.choice(aircraft, n_flights)
        _batched(
            conn,
            Flight.__table__,
            [
                {
                    "id": k + 1,
                    "aircraft_id": int(fl_ac[k]),
                    "sortie": f"S{k + 1:05d}",
                    "date": date(2026, 1, 1) + timedelta(days=int(k // 4)),
                    "crew": "",
                    "notes": "",
                    "metadata": {},
                    "created_at": now,
                }
                for k in range(n_flights)
            ],
        )
        _batched(
            conn,
            Record.__table__,
            [
                {
                    "id": k + 1,
                    "flight_id": k + 1,
                    "source_name": f"S{k + 1:05d}.csv",
                    "source_path": "",
                    "format": "csv",
                    "size_bytes": 10**8,
                    "sha256": f"{k:064x}",
                    "version": 1,
                    "reader": "csv",
                    "reader_version": "",
                    "duration": 7200.0,
                    "status": "ok",
                    "metadata": {},
                    "ingested_at": now,
                    "ingested_by": "bench",
                }
                for k in range(n_flights)
            ],
        )
        flight = rng.integers(1, n_flights + 1, n_maneuvers)
        types = rng.choice(TYPES, n_maneuvers)
        t0 = rng.uniform(0, 7000, n_maneuvers)
        alt = rng.uniform(300, 12000, n_maneuvers)
        mach = rng.uniform(0.1, 0.85, n_maneuvers)
        quality = rng.uniform(0, 1, n_maneuvers)
        cfg_idx = rng.integers(0, len(CONFIGS), n_maneuvers)
        m_rows = []
        for i in range(n_maneuvers):
            a = int(fl_ac[flight[i] - 1])
            m_rows.append(
                {
                    "id": i + 1,
                    "record_id": int(flight[i]),
                    "flight_id": int(flight[i]),
                    "aircraft_id": a,
                    "t_start": float(t0[i]),
                    "t_end": float(t0[i] + 30.0),
                    "type": str(types[i]),
                    "input_type": "3211",
                    "axis": "pitch",
                    "configuration_id": cfg_of[a][int(cfg_idx[i])],
                    "quality": float(quality[i]),
                    "quality_flags": [],
                    "source": "auto",
                    "name": "",
                    "notes": "",
                    "created_at": now,
                    "updated_at": now,
                    "altitude": float(alt[i]),
                    "mach": float(mach[i]),
                    "vcas": float(mach[i] * 340.0 * (1 - alt[i] / 44300) ** 2.1),
                    "vtas": float(mach[i] * 320.0),
                    "qbar": float(0.7 * 101325 * mach[i] ** 2),
                    "alpha_trim": 0.05,
                    "load_factor": 1.0,
                    "mass": 1000.0,
                    "cg_mac": 0.25,
                }
            )
        _batched(conn, Maneuver.__table__, m_rows)
        conn.execute(
            insert(Campaign),
            [
                {
                    "id": 1,
                    "name": "bench-campaign",
                    "aircraft_id": 1,
                    "description": "",
                    "created_at": now,
                }
            ],
        )
        tp_rows = []
        for k in range(n_points):
            tp_rows.append(
                {
                    "id": k + 1,
                    "campaign_id": 1,
                    "name": f"TP{k + 1:03d}",
                    "maneuver_type": TYPES[k % len(TYPES)],
                    "altitude": 1000.0 + 1000.0 * ((k // len(TYPES)) % 10),
                    "altitude_tol": 150.0,
                    "mach": 0.2 + 0.1 * (k // 80 % 6),
                    "mach_tol": 0.02,
                    "configuration": {"gear": "up"},
                    "priority": 1,
                    "notes": "",
                }
            )
        _batched(conn, TestPoint.__table__, tp_rows)
        conn.execute(
            insert(User), [{"id": 1, "name": "bench", "role": "reviewer", "created_at": now}]
        )
        n_runs = int(n_maneuvers * run_fraction)
        run_m = rng.choice(np.arange(1, n_maneuvers + 1), n_runs, replace=False)
        run_rows, in_rows, est_rows, rev_rows = [], [], [], []
        for k, mid in enumerate(run_m):
            rid = k + 1
            run_rows.append(
                {
                    "id": rid,
                    "kind": "derivatives",
                    "method": "oe",
                    "model": "short_period",
                    "aircraft_id": 1,
                    "parameters": {},
                    "code_version": "bench",
                    "status": "done",
                    "result": {},
                    "started_at": now,
                    "created_by": "bench",
                }
            )
            in_rows.append({"run_id": rid, "maneuver_id": int(mid), "data_hash": ""})
            for p, v in (("CLa", 5.0), ("Cma", -0.8), ("Cmq", -12.0)):
                est_rows.append(
                    {
                        "run_id": rid,
                        "parameter": p,
                        "value": v * (1 + 0.05 * rng.normal()),
                        "std_error": abs(v) * 0.02,
                        "unit": "1/rad",
                        "extra": {},
                    }
                )
            if k % 3 == 0:
                rev_rows.append(
                    {
                        "run_id": rid,
                        "verdict": "accepted",
                        "reviewer_id": 1,
                        "comment": "",
                        "created_at": now,
                    }
                )
        _batched(conn, AnalysisRun.__table__, run_rows)
        _batched(conn, RunInput.__table__, in_rows)
        _batched(conn, Estimate.__table__, est_rows)
        _batched(conn, Review.__table__, rev_rows)
    if engine.dialect.name == "postgresql":
        with engine.begin() as conn:
            for tbl in ("maneuvers", "configurations", "run_inputs"):
                conn.exec_driver_sql(f"ANALYZE {tbl}")
            for tbl in (
                "aircraft",
                "configurations",
                "flights",
                "records",
                "maneuvers",
                "analysis_runs",
                "estimates",
                "reviews",
                "users",
                "campaigns",
                "test_points",
                "run_inputs",
            ):
                conn.exec_driver_sql(
                    f"SELECT setval(pg_get_serial_sequence('{tbl}', 'id'), "
                    f"(SELECT COALESCE(MAX(id), 1) FROM {tbl}))"
                )
    else:
        with engine.begin() as conn:
            conn.exec_driver_sql("ANALYZE")
    engine.dispose()
    from ftdb.permissions import login, own_name
    from ftdb.testpoints import match

    cat = Catalog(load_settings(url=url))
    # the bulk rows hold no user of this process: on PostgreSQL its database login would be
    # refused, so it becomes the catalog's admin (on SQLite the OS login, as a new catalog's)
    me = own_name(cat)
    with cat.engine.begin() as conn:
        if conn.execute(select(User.id).where(User.name == me)).first() is None:
            conn.execute(insert(User).values(name=me, role="admin", login=login(cat),
                                             created_at=now))  # fmt: skip
    match(cat, "bench-campaign")
    with cat.engine.begin() as conn:  # statistics after matching: test_point_id is now set
        conn.exec_driver_sql("ANALYZE")
    cat.close()
    return {
        "flights": n_flights,
        "maneuvers": n_maneuvers,
        "test_points": n_points,
        "runs": len(run_rows),
    }
