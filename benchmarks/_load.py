"""Mixed concurrent load on a throwaway PostgreSQL database: writers ingesting their own
files, readers (catalog queries, or dashboard pages under Streamlit's AppTest), a gc loop;
then the consistency check of benchmarks/reliability.py. Used by reliability.py and scale.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]

WRITER = """
import json, sys, time
from pathlib import Path
from ftdb.catalog import Catalog
from ingest.pipeline import ingest_path
files = json.loads(sys.argv[1])
cat = Catalog.open(); done = []; errors = []
until = time.time() + float(sys.argv[2])  # from when this writer is ready
for k, (csv, prof) in enumerate(files):
    if k and time.time() > until:
        break
    try:
        r = ingest_path(cat, csv, profile=prof, aircraft="test-ac")
        done.append(r.record_id) if r.status == "ingested" else errors.append(r.error)
    except Exception as e:
        errors.append(f"{type(e).__name__}: {e}")
print(json.dumps({"done": done, "errors": errors}))
"""

READER = """
import json, sys, time
from ftdb.catalog import Catalog
from ftdb.query import ManeuverFilter, query_maneuvers
cat = Catalog.open(); times = []; errors = 0
until = time.time() + float(sys.argv[1])  # from when this reader is ready
while not times or time.time() < until:
    t0 = time.perf_counter()
    try:
        df = query_maneuvers(cat, ManeuverFilter())
        if len(df):
            row = df.iloc[len(times) % len(df)]
            rid, t0, t1 = int(row["record_id"]), float(row["t_start"]), float(row["t_end"])
            cat.read_channels(rid, t0=t0, t1=t1)
    except Exception:
        errors += 1
    times.append(time.perf_counter() - t0)
    time.sleep(0.2)
print(json.dumps({"times": times, "errors": errors}))
"""


PAGES = """
import json, sys, time
from streamlit.testing.v1 import AppTest
pages = ["overview", "maneuvers", "estimates", "flights"]
times = []; errors = 0; i = 0
until = time.time() + float(sys.argv[1])  # from when this session is ready
while not times or time.time() < until:
    name = pages[i % len(pages)]; i += 1
    at = AppTest.from_string(f"from app.dashboard.views.{name} import render\\nrender()",
                             default_timeout=120)
    t0 = time.perf_counter()
    try:
        at.run()
        errors += bool(at.exception)
    except Exception:
        errors += 1
    times.append(time.perf_counter() - t0)
print(json.dumps({"times": times, "errors": errors}))
"""


ANALYST = """
import json, random, sys, time
from sqlalchemy import exists, select
from ftdb.catalog import Catalog
from ftdb.maneuvers import ManeuverSpec, add_maneuvers
from ftdb.models import Maneuver, Record
from analysis.jobs.derivatives import run_derivatives
cat = Catalog.open(); runs = []; errors = []
until = time.time() + float(sys.argv[1])
while not runs or time.time() < until:
    with cat.session() as s:  # label a window of a new record as a maneuver, then analyse it
        bare = ~exists().where(Maneuver.record_id == Record.id)
        recs = s.scalars(select(Record).where(bare)).all()
        if not recs:
            mid = None
        else:
            (m,) = add_maneuvers(s, random.choice(recs), [ManeuverSpec(2.0, 18.0, "short_period")])
            s.flush()
            mid = m.id
    if mid is None:
        time.sleep(1.0)
        if time.time() > until + 60:
            break
        continue
    try:
        runs.append(run_derivatives(cat, [mid], method="ee").run_id)
    except Exception as e:  # a failed run is recorded on the run; the error counted here
        errors.append(f"{type(e).__name__}: {e}"[:200])
        runs.append(None)
print(json.dumps({"runs": runs, "errors": errors}))
"""


def mixed_load(
    root: Path,
    pg: str | None,
    seconds: float,
    *,
    env_of: Callable[[str, str], dict[str, str]],
    ftdb: Callable[..., Any],
    consistency: Callable[[dict[str, str]], dict[str, Any]],
    writers: int = 4,
    readers: int = 8,
    pages: bool = False,
) -> dict:
    import sqlalchemy as sa

    from tests.ingest_fixtures import write_flight

    name = f"ftdb_rel_{uuid.uuid4().hex[:8]}"
    admin = None
    if pg is None:  # SQLite: one file, writers take turns
        root.mkdir(parents=True, exist_ok=True)
        url = f"sqlite:///{root / 'load.db'}"
    else:
        pg = pg.replace("postgresql://", "postgresql+psycopg://", 1)
        admin = sa.create_engine(pg, isolation_level="AUTOCOMMIT")
        with admin.connect() as c:
            c.execute(sa.text(f'CREATE DATABASE "{name}"'))
        url = pg.rsplit("/", 1)[0] + f"/{name}"
    env = env_of(url, str(root / "store"))
    try:
        ftdb(env, "init")
        from ftdb.catalog import Catalog
        from ftdb.settings import load_settings
        from tests.ingest_fixtures import AIRCRAFT

        setup = Catalog(load_settings(url=url, data=str(root / "store")))
        inertias = {"ix": 1300.0, "iy": 1800.0, "iz": 2600.0, "ixz": 0.0}
        ac = {**AIRCRAFT, "configurations": [{**c, **inertias} for c in AIRCRAFT["configurations"]]}
        setup.add_aircraft(ac)  # the files' aircraft, with inertias so that analyses run
        setup.close()
        per_writer = max(3, int(seconds / 6))
        plans = []
        for w in range(writers):
            files = []
            for k in range(per_writer):
                d = root / f"w{w}" / f"f{k}"
                csv, prof, _ = write_flight(d, name=f"w{w}-{k}", duration=20.0, seed=100 * w + k)
                files.append((str(csv), str(prof)))
            plans.append(files)
        until = time.time() + seconds
        procs = [
            subprocess.Popen([sys.executable, "-c", WRITER, json.dumps(f), str(seconds)],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, cwd=REPO)
            for f in plans
        ]  # fmt: skip
        procs += [
            subprocess.Popen([sys.executable, "-c", PAGES if pages else READER, str(seconds)],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             cwd=REPO)
            for _ in range(readers)
        ]  # fmt: skip
        procs.append(subprocess.Popen([sys.executable, "-c", ANALYST, str(seconds)], env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                      cwd=REPO))  # fmt: skip
        gc_runs = gc_tracebacks = 0
        while time.time() < until or any(p.poll() is None for p in procs[:writers]):
            g = ftdb(env, "store", "gc", "--grace", "0", "--json")  # leases alone protect
            gc_runs += 1
            gc_tracebacks += g.stderr.count("Traceback")
            time.sleep(2.0)
        outs = [p.communicate(timeout=seconds + 600) for p in procs]
        results = [json.loads(o.strip().splitlines()[-1]) if o.strip() else {} for o, _ in outs]
        w_res, r_res, a_res = results[:writers], results[writers:-1], results[-1]
        done = sorted(i for r in w_res for i in r.get("done", []))
        errors = [e for r in w_res for e in r.get("errors", [])]
        times = sorted(t for r in r_res for t in r.get("times", []))
        with sa.create_engine(url).connect() as c:
            records = c.execute(sa.text("SELECT count(*) FROM records")).scalar_one()
        tracebacks = gc_tracebacks + sum(e.count("Traceback") for _, e in outs)
        return {
            "writers": writers,
            "readers": readers,
            "seconds": seconds,
            "ingested": len(done),
            "writer_errors": errors[:10],
            "records_in_catalog": int(records),
            "lost": len(done) - int(records),
            "reader_errors": sum(r.get("errors", 0) for r in r_res),
            "page_p95_s": times[int(0.95 * (len(times) - 1))] if times else None,
            "page_median_s": times[len(times) // 2] if times else None,
            "gc_runs": gc_runs,
            "analysis_runs": len(a_res.get("runs", [])),
            "analysis_errors": a_res.get("errors", [])[:5],
            "tracebacks": tracebacks,
            "consistency": consistency(env),
        }
    finally:
        if admin is not None:
            with admin.connect() as c:
                c.execute(sa.text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
            admin.dispose()
