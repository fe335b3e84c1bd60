"""Scale: batch throughput on Dask workers, and a team's mixed load on PostgreSQL.

1. ``ftdb analyze batch`` over 200 short-period maneuvers (``--quick``: 24) on a LocalCluster
   of 2 workers against the same batch on a LocalCluster of 1 worker (target >= 1.7x on a
   2-core machine: the cluster's own overhead is in both).
2. A mixed load on a throwaway PostgreSQL database: 4 writers ingesting their own files,
   8 dashboard sessions rendering pages (Streamlit AppTest processes), a gc loop, for 300 s
   (``--quick``: 2 writers and 4 sessions for 10 s); nothing lost, p95 page time reported
   beside the median.

Figures go to benchmarks/results/scale.json (scale_quick.json with --quick).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks._common import figure, run_group  # noqa: E402
from benchmarks.reliability import _env, consistency, ftdb  # noqa: E402


def _catalog(root: Path, n: int):
    """A SQLite catalog with ``n`` simulated 10-s short-period maneuvers of one aircraft."""
    from ftdb import sim
    from ftdb.catalog import Catalog
    from ftdb.settings import load_settings
    from tests.catalog_fill import add_maneuver_record
    from tests.test_estimation_job import UNITS, _definition, noisy_short_period

    url, data = f"sqlite:///{root / 'scale.db'}", str(root / "store")
    os.environ.update({"FTDB_URL": url, "FTDB_DATA": data})
    cat = Catalog(load_settings(url=url, data=data))
    cat.init()
    cat.add_aircraft(_definition())
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    t, ch = noisy_short_period(ac, tp, t0=1.0, dt=0.5, duration=10.0, seed=0, noise_seed=1)
    rng = __import__("numpy").random.default_rng(2)
    for i in range(n):
        noisy = {k: v + rng.normal(0, 1e-4, v.shape) for k, v in ch.items()}
        add_maneuver_record(cat, "ftdb-light", f"S{i}", t, noisy, UNITS, "short_period")
    return cat, ac.aero_for("clean")


def throughput(root: Path, n: int) -> dict:
    from analysis.jobs.batch import run_batch
    from ftdb.parallel import cluster

    cat, aero = _catalog(root, n)
    out = {}
    for workers in (1, 2):
        with cluster(workers) as client:
            address = client.scheduler.address
            run_batch(cat, [1], scheduler=address, fixed={"CLq": aero.CLq})  # warm the workers
            t0 = time.perf_counter()
            res = run_batch(cat, list(range(2, n + 1)), scheduler=address,
                            fixed={"CLq": aero.CLq})  # fmt: skip
            wall = time.perf_counter() - t0
        errors = sorted({(i.error or "")[-300:] for i in res.items if i.status == "failed"})
        out[workers] = {"wall_s": wall, "per_s": (n - 1) / wall, "done": res.n_done,
                        "failed": res.n_failed, "errors": errors[:3]}  # fmt: skip
    cat.close()
    return out


def figures(quick: bool, pg: str, root: Path) -> tuple[list[dict], dict]:
    """Both parts in the scratch folder ``root``; (figures, {"consistency": the load's})."""
    n_batch = 24 if quick else 200
    tp = throughput(root / "batch", n_batch)
    print(f"batch: {tp}", flush=True)
    from benchmarks._load import mixed_load

    ld = mixed_load(root / "load", pg, 10.0 if quick else 300.0, env_of=_env, ftdb=ftdb,
                    consistency=consistency, pages=True, writers=2 if quick else 4,
                    readers=4 if quick else 8)  # fmt: skip
    speedup = tp[2]["per_s"] / tp[1]["per_s"]
    # a throughput of failed runs is no throughput: every maneuver done on both clusters
    all_done = all(tp[w]["failed"] == 0 and tp[w]["done"] == n_batch - 1 for w in (1, 2))
    lost = max(ld["lost"], 0) + max(ld["consistency"]["damaged_or_missing"], 0)
    figs = [
        figure("batch throughput, 2 workers", tp[2]["per_s"], "maneuvers/s", tp[1]["per_s"],
               ">= 1.7x the 1-worker cluster, every run done", speedup >= 1.7 and all_done,
               speedup=speedup, all_done=all_done, runs=tp),
        figure("mixed load: lost records", lost, "count", None, "0", lost == 0,
               ingested=ld["ingested"], writers=ld["writers"], sessions=ld["readers"],
               seconds=ld["seconds"], writer_errors=ld["writer_errors"]),
        figure("mixed load: dashboard page p95", ld["page_p95_s"] or float("nan"), "s",
               ld["page_median_s"], "reported (baseline: median)",
               ld["page_p95_s"] is not None, page_errors=ld["reader_errors"]),
    ]  # fmt: skip
    return figs, {"consistency": ld["consistency"]}


if __name__ == "__main__":
    run_group("scale", figures, __doc__, pg=True, scratch="ftdb-scale-",
              quick_help="24 maneuvers, a 10-s load of 2 writers, 4 sessions")  # fmt: skip
