"""Query benchmark: maneuver queries and test-point coverage on a large catalog.

A synthetic catalog of 1,000 flights and 100,000 maneuvers (``--quick``: 100 and 10,000) is
built on SQLite and, when reachable, PostgreSQL (``--pg-admin URL``, default the local server;
a throwaway database). Each query's median latency is compared with a baseline measured in the
same run: loading the maneuver table (joined with conditions and configurations) into pandas
and filtering it there. Target: median <= 20 ms per query, with the query plan using indexes.

    python benchmarks/query.py [--quick] [--no-pg]

Results: benchmarks/results/query.json (``--quick``: query_quick.json).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

import pandas as pd
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import figure, median_time, write_results  # noqa: E402
from benchmarks.synthetic_catalog import build  # noqa: E402
from ftdb.catalog import Catalog  # noqa: E402
from ftdb.query import ManeuverFilter, explain, query_maneuvers  # noqa: E402
from ftdb.settings import load_settings  # noqa: E402
from ftdb.testpoints import coverage, explain_coverage  # noqa: E402

TARGET_S = 0.020
QUERIES = {
    "type+mach+alt+config": ManeuverFilter(
        type="short_period",
        conditions={"mach": (0.5, 0.7), "altitude": (3000.0, 6000.0)},
        config={"flaps": "0", "gear": "up"},
    ),
    "type+aircraft+mach+quality": ManeuverFilter(
        type="dutch_roll",
        aircraft="bench-light",
        conditions={"mach": (0.3, 0.4)},
        quality=(0.7, None),
    ),
}

BASELINE_SQL = """
SELECT m.id, m.type, m.quality, m.test_point_id, a.name AS aircraft, c.flaps_deg, c.gear,
       m.mach, m.altitude
FROM maneuvers m
LEFT JOIN configurations c ON c.id = m.configuration_id
LEFT JOIN aircraft a ON a.id = m.aircraft_id
"""


def _baseline(engine, name: str):
    def run():
        df = pd.read_sql(BASELINE_SQL, engine)
        if name == "type+mach+alt+config":
            sel = df[
                (df.type == "short_period")
                & df.mach.between(0.5, 0.7)
                & df.altitude.between(3000, 6000)
                & (df.flaps_deg == 0)
                & (df.gear == "up")
            ]
        elif name == "coverage":
            sel = df[df.test_point_id.notna()].groupby("test_point_id").quality.max()
        else:
            sel = df[
                (df.type == "dutch_roll")
                & (df.aircraft == "bench-light")
                & df.mach.between(0.3, 0.4)
                & (df.quality >= 0.7)
            ]
        return len(sel)

    return run


def _cpu_median(fn, repeat: int) -> float:
    """Median process CPU time [s] of ``fn`` (this process only; the database server of
    PostgreSQL is not included)."""
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def _uses_index(plan: str) -> bool:
    p = plan.lower()
    return (
        "using index" in p
        or "using covering index" in p
        or "index scan" in p
        or "index only scan" in p
        or "bitmap index scan" in p
    )


def bench_backend(label: str, url: str, n_flights: int, n_maneuvers: int, repeat: int):
    print(f"== {label}: building {n_flights} flights / {n_maneuvers} maneuvers")
    counts = build(url, n_flights=n_flights, n_maneuvers=n_maneuvers)
    cat = Catalog(load_settings(url=url, data=tempfile.mkdtemp()))
    figs = []
    for name, filt in QUERIES.items():
        n = len(query_maneuvers(cat, filt))
        t = median_time(lambda f=filt: query_maneuvers(cat, f), repeat=repeat)
        cpu = _cpu_median(lambda f=filt: query_maneuvers(cat, f), repeat)
        base = median_time(_baseline(cat.engine, name), repeat=max(3, repeat // 5), warmup=1)
        plan = explain(cat, filt)
        idx = _uses_index(plan)
        figs.append(
            figure(
                f"{label} query {name} median latency",
                t * 1e3,
                "ms",
                base * 1e3,
                "<= 20 ms, plan uses indexes",
                t <= TARGET_S and idx,
                rows=n,
                cpu_ms=cpu * 1e3,
                uses_index=idx,
                plan=plan.splitlines()[:8],
            )
        )
    rows = coverage(cat, "bench-campaign")
    t = median_time(lambda: coverage(cat, "bench-campaign"), repeat=repeat)
    cpu = _cpu_median(lambda: coverage(cat, "bench-campaign"), repeat)
    base = median_time(_baseline(cat.engine, "coverage"), repeat=max(3, repeat // 5), warmup=1)
    plan = explain_coverage(cat, "bench-campaign")
    figs.append(
        figure(
            f"{label} coverage of {counts['test_points']}-point campaign median latency",
            t * 1e3,
            "ms",
            base * 1e3,
            "<= 20 ms, plan uses indexes",
            t <= TARGET_S and _uses_index(plan),
            rows=len(rows),
            maneuvers=sum(len(r["maneuvers"]) for r in rows),
            runs=sum(len(r["runs"]) for r in rows),
            cpu_ms=cpu * 1e3,
            uses_index=_uses_index(plan),
            plan=plan.splitlines()[:24],
        )
    )
    cat.close()
    return figs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10,000 maneuvers instead of 100,000")
    ap.add_argument("--no-pg", action="store_true", help="SQLite only")
    ap.add_argument("--pg-admin", default="postgresql://postgres@127.0.0.1:5432/postgres")
    args = ap.parse_args()
    n_f, n_m, rep = (100, 10_000, 10) if args.quick else (1000, 100_000, 25)
    figs = []
    with tempfile.TemporaryDirectory() as tmp:
        figs += bench_backend("sqlite", f"sqlite:///{tmp}/bench.db", n_f, n_m, rep)
    if not args.no_pg:
        admin_url = make_url(args.pg_admin).set(drivername="postgresql+psycopg")
        name = f"ftdb_bench_{uuid.uuid4().hex[:8]}"
        try:
            admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
            with admin.connect() as c:
                c.execute(text(f'CREATE DATABASE "{name}"'))
        except Exception as exc:  # noqa: BLE001
            print(f"PostgreSQL not reachable ({exc.__class__.__name__}); SQLite only")
        else:
            try:
                url = admin_url.set(database=name).render_as_string(hide_password=False)
                figs += bench_backend("postgresql", url, n_f, n_m, rep)
            finally:
                with admin.connect() as c:
                    c.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    results = "query_quick" if args.quick else "query"  # a quick run keeps the full results
    write_results(results, figs, quick=args.quick, maneuvers=n_m, flights=n_f)


if __name__ == "__main__":
    main()
