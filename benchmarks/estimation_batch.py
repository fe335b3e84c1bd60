"""Benchmark of the batch derivatives job (analysis.jobs.batch.run_batch): throughput of one
output-error run per maneuver over 200 maneuvers (quick: 40) of a generated SQLite catalog,
1 worker (in process) against 2 worker processes, both measured in the same run on the same
catalog; target 2 workers >= 1.6x the throughput of 1.

Each repeat runs both configurations back to back (order alternating), and the figure is the
ratio of the median wall times. Beside it: the sum of the jobs' CPU time (the work), the
parent's CPU time (it only hands out chunks and collects small summaries), ``cpu_time_bound``
= serial jobs' CPU / the busiest worker process's CPU (the speed-up two idle cores would give)
and the load average: on shared cores the wall-time ratio is bounded by the CPU the machine
gives (with Linux autogroup scheduling, all processes of one session share one CPU share).

    python benchmarks/estimation_batch.py [--quick]

writes benchmarks/results/estimation_batch.json; ``batch_figures(quick)`` returns the figures
(``benchmarks/estimation.py`` section (c) calls it).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from analysis.estimation.synthetic import AIRCRAFT, short_period_maneuver  # noqa: E402
from benchmarks._common import figure, sqlite_catalog, write_results  # noqa: E402

DURATION_S = 10.0
UNITS = {"alpha": "rad", "q": "rad/s", "az": "m/s^2", "de": "rad", "qbar": "Pa",
         "vtas": "m/s", "theta": "rad", "phi": "rad"}  # fmt: skip


def build_catalog(root: Path, n: int, seed: int = 0):
    """A SQLite catalog with one aircraft and ``n`` synthetic 10-s short-period maneuvers
    (3211 elevator, noise and biases; analysis.estimation.synthetic) on one 50-Hz record."""
    from ftdb.maneuvers import ManeuverSpec, add_maneuvers
    from ftdb.models import Channel, Record, RecordFile
    from ftdb.store import ChannelMeta, make_table, seconds_to_ns

    cat = sqlite_catalog(root, "bench-sp", AIRCRAFT)
    rng = np.random.default_rng(seed)
    parts, starts = [], []
    t_next = 0.0
    for _ in range(n):
        man, _, _ = short_period_maneuver(rng, duration=DURATION_S)
        sig = {k: np.asarray(man[k], float) for k in ("alpha", "q", "az", "de", "qbar", "vtas")}
        sig["theta"] = sig["alpha"].copy()  # level flight: flight-path angle zero
        sig["phi"] = np.zeros_like(sig["alpha"])
        starts.append((t_next, t_next + float(man.t[-1])))
        parts.append((t_next + man.t, sig))
        t_next += float(man.t[-1]) + 1.0  # 1 s between maneuvers
    dt = float(parts[0][0][1] - parts[0][0][0])
    t = np.arange(0.0, t_next, dt)
    cols = {k: np.interp(t, np.concatenate([p[0] for p in parts]),
                         np.concatenate([p[1][k] for p in parts])) for k in UNITS}  # fmt: skip
    stored = cat.store.write(
        make_table(seconds_to_ns(t), cols, {k: ChannelMeta(unit=u) for k, u in UNITS.items()})
    )
    with cat.session() as s:
        ac = cat.aircraft(s, "bench-sp")
        fl = cat.get_or_create_flight(s, ac, "B1")
        rec = Record(
            flight_id=fl.id,
            source_name="bench.parquet",
            format="parquet",
            size_bytes=stored.size_bytes,
            sha256=stored.sha256,
            duration=float(t[-1]),
        )
        f = RecordFile(
            group="fast",
            sample_rate=1 / dt,
            n_samples=len(t),
            t_first_ns=stored.t_first_ns,
            t_last_ns=stored.t_last_ns,
            path=stored.path,
            sha256=stored.sha256,
            size_bytes=stored.size_bytes,
        )
        rec.files.append(f)
        s.add(rec)
        s.flush()
        for k, u in UNITS.items():
            s.add(Channel(record_id=rec.id, file_id=f.id, name=k, unit=u, n_samples=len(t)))
        cfg = ac.configurations[0].id
        specs = [ManeuverSpec(t_start=t0, t_end=t1, type="short_period", configuration_id=cfg)
                 for t0, t1 in starts]  # fmt: skip
        add_maneuvers(s, rec, specs)
    return cat


def _measure(cat, workers: int) -> dict[str, float]:
    from analysis.jobs.batch import run_batch

    c0 = time.process_time()
    res = run_batch(cat, "type=short_period", model="short_period", method="oe",
                    workers=workers)  # fmt: skip
    parent_cpu = time.process_time() - c0
    if res.n_failed:
        errors = {i.error for i in res.items if i.error}
        raise RuntimeError(f"{res.n_failed} maneuvers failed in the benchmark: {errors}")
    last: dict[int, float] = {}
    for i in res.items:
        last[i.worker] = max(last.get(i.worker, 0.0), i.process_cpu_s)
    return {
        "wall_s": res.wall_s,
        "jobs_cpu_s": sum(i.cpu_s for i in res.items),
        # the busiest worker process's CPU time (start-up included for a worker process)
        "worker_cpu_s": max(last.values()),
        "parent_cpu_s": parent_cpu,
        "estimates": [i.estimates for i in res.items],
    }


def batch_figures(quick: bool) -> list[dict]:
    """Figures: 1-worker wall time, 2-worker wall time, their throughput ratio (>= 1.6)."""
    n = 40 if quick else 200
    repeats = 1 if quick else 3
    with tempfile.TemporaryDirectory(prefix="ftdb-batch-bench-") as tmp:
        t0 = time.perf_counter()
        cat = build_catalog(Path(tmp), n)
        build_s = time.perf_counter() - t0
        one, two = [], []
        for r in range(repeats):
            order = (1, 2) if r % 2 == 0 else (2, 1)
            for w in order:
                (one if w == 1 else two).append(_measure(cat, w))
        cat.close()
    # identical numbers in and out of the worker processes
    same = all(a == b for a, b in zip(one[0]["estimates"], two[0]["estimates"], strict=True))
    t1 = statistics.median(m["wall_s"] for m in one)
    t2 = statistics.median(m["wall_s"] for m in two)
    speedup = t1 / t2
    # what two idle cores would give: the serial jobs' CPU over the busiest worker's CPU
    cpu_bound = statistics.median(m["jobs_cpu_s"] for m in one) / statistics.median(
        m["worker_cpu_s"] for m in two
    )
    jobs_cpu1 = statistics.median(m["jobs_cpu_s"] for m in one)
    load = os.getloadavg()
    common = {"maneuvers": n, "maneuver_s": DURATION_S, "repeats": repeats,
              "cpus": os.cpu_count(), "load_average": load}  # fmt: skip
    return [
        figure(f"batch of {n} maneuvers, 1 worker (in process)", t1, "s", jobs_cpu1, "-", True,
               per_maneuver_s=t1 / n, jobs_cpu_s=jobs_cpu1,
               baseline_is="the jobs' CPU time (the work; wall / CPU - 1: the overhead)",
               **common),
        figure(f"batch of {n} maneuvers, 2 worker processes", t2, "s", t1, "-", True,
               jobs_cpu_s=statistics.median(m["jobs_cpu_s"] for m in two),
               parent_cpu_s=statistics.median(m["parent_cpu_s"] for m in two),
               baseline_is="1 worker (in process), same run", **common),
        figure(f"batch of {n} maneuvers, 2 workers vs 1, throughput ratio", speedup, "x", 1.0,
               ">= 1.6", speedup >= 1.6, cpu_time_bound=cpu_bound, identical_estimates=same,
               catalog_build_s=build_s,
               serial_walls_s=[m["wall_s"] for m in one],
               parallel_walls_s=[m["wall_s"] for m in two], **common),
    ]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="40 maneuvers, one repeat")
    args = ap.parse_args()
    t0 = time.perf_counter()
    figs = batch_figures(args.quick)
    write_results(
        "estimation_batch_quick" if args.quick else "estimation_batch",
        figs,
        quick=args.quick,
        wall_time_s=time.perf_counter() - t0,
        note="the machine's 2 cores are shared with other work; wall times include its load",
    )


if __name__ == "__main__":
    main()
