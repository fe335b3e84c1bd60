"""Benchmark of the `ftdb` command's own cost: start-up, a usage error, a listing, and the
wrapper around an analysis.

Every command runs as a subprocess of the console script beside this interpreter (as a user
runs it) on a throwaway SQLite catalog holding one 60-s 10-Hz longitudinal maneuver
(``benchmarks.estimation_speed.longitudinal_case``); medians of N runs after one warm-up run
of each. The children run without ``PYTHONDONTWRITEBYTECODE`` (an installed ftdb has its
modules byte-compiled; with it set, every run compiles ~60 project modules again).

(a) `ftdb --help`: wall [s]; target <= 0.3 s. Baseline: `python -c pass` (interpreter start).
(b) a usage error, `ftdb analyze derivatives -m ID --model bogus` (exit 2, one line): wall;
    target <= 0.3 s; baseline `python -c pass`.
(c) `ftdb flights list`: wall; target <= 1 s (a catalog query and a table); baseline
    `python -c pass`.
(d) `ftdb analyze derivatives -m ID --model longitudinal --biases ax,az --json`: the
    command's CPU (user + sys) less the estimator's in-run CPU (``output_error`` inside
    ``run_derivatives`` in this process, imports done, ``time.process_time``): the wrapper's
    own cost (imports, catalog reads, request checks, writing the run and its series);
    target <= 1 s; baseline the estimator's in-run CPU. The command's CPU beside
    `python -c pass` is given too.

    python benchmarks/cli.py [--quick]

writes benchmarks/results/cli.json (quick: cli_quick.json).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import json  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks._common import figure, run_group  # noqa: E402
from benchmarks.estimation_speed import FTDB, build_catalog, longitudinal_case  # noqa: E402

JOB = {"model": "longitudinal", "bias_free": ("ax", "az")}
JOB_ARGS = ("--model", "longitudinal", "--biases", "ax,az", "--json")


def _child(args: list[str], env: dict[str, str], codes: tuple[int, ...] = (0,)):
    """(wall [s], user + sys CPU [s], stdout, stderr) of one child process."""
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    p = subprocess.run(args, env=env, capture_output=True, text=True, check=False)
    wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode not in codes:
        raise RuntimeError(f"{' '.join(args)} exited {p.returncode}: {p.stderr[-400:]}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return wall, cpu, p.stdout, p.stderr


def _median(runs: list[tuple], i: int) -> float:
    return statistics.median(r[i] for r in runs)


def _estimator_cpu(cat, mid: int) -> tuple[float, float]:
    """(job CPU, estimator CPU) [s] of one ``run_derivatives`` in this process: the
    estimator's share timed by wrapping ``output_error`` where the job imports it."""
    import analysis.estimation.output_error  # noqa: F401 - the module (its name is shadowed)
    from analysis.jobs.derivatives import run_derivatives

    oe_mod = sys.modules["analysis.estimation.output_error"]
    original, spent = oe_mod.output_error, []

    def timed(*a, **kw):
        c0 = time.process_time()
        try:
            return original(*a, **kw)
        finally:
            spent.append(time.process_time() - c0)

    oe_mod.output_error = timed
    try:
        c0 = time.process_time()
        run_derivatives(cat, [mid], **JOB)
        job = time.process_time() - c0
    finally:
        oe_mod.output_error = original
    return job, sum(spent)


def figures(quick: bool) -> list[dict]:
    n = 3 if quick else 9
    man, _, _ = longitudinal_case()
    with tempfile.TemporaryDirectory(prefix="ftdb-cli-bench-") as tmp:
        cat, mid = build_catalog(Path(tmp), man)
        env = {**os.environ, "FTDB_URL": cat.settings.url, "FTDB_DATA": cat.settings.data}
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        _estimator_cpu(cat, mid)  # warm-up: imports and caches of this process
        help_args, list_args = [*FTDB, "--help"], [*FTDB, "flights", "list"]
        bogus = [*FTDB, "analyze", "derivatives", "-m", str(mid), "--model", "bogus"]
        job_args = [*FTDB, "analyze", "derivatives", "-m", str(mid), *JOB_ARGS]
        for args, codes in ((help_args, (0,)), (bogus, (2,)), (list_args, (0,)), (job_args, (0,))):
            _child(args, env, codes)  # warm-up: byte-compiled modules, file caches
        base, helps, errors, lists, jobs, in_run = [], [], [], [], [], []
        for _ in range(n):
            base.append(_child([sys.executable, "-c", "pass"], env))
            helps.append(_child(help_args, env))
            errors.append(_child(bogus, env, codes=(2,)))
            lists.append(_child(list_args, env))
            jobs.append(_child(job_args, env))
            in_run.append(_estimator_cpu(cat, mid))
        assert "--model must be one of" in errors[0][3], errors[0][3]
        run = json.loads(jobs[0][2])
        assert run["estimates"], run
    py_wall, py_cpu = _median(base, 0), _median(base, 1)
    est_cpu = statistics.median(e for _, e in in_run)
    job_cpu = statistics.median(j for j, _ in in_run)
    cmd_cpu = _median(jobs, 1)
    extra = {"repeats": n, "estimator_in_run_cpu_s": est_cpu, "job_in_run_cpu_s": job_cpu,
             "baseline_method": "python -c pass (interpreter start-up), wall"}  # fmt: skip
    out = []
    for name, runs, target, limit in (
        ("ftdb --help wall", helps, "<= 0.3 s", 0.3),
        ("usage error (analyze derivatives --model bogus) wall", errors, "<= 0.3 s", 0.3),
        ("ftdb flights list wall (one flight)", lists, "<= 1 s", 1.0),
    ):
        wall = _median(runs, 0)
        walls = [r[0] for r in runs]
        out.append(figure(name, wall, "s", py_wall, target, wall <= limit,
                          cpu_s=_median(runs, 1), walls_s=walls, **extra))  # fmt: skip
    overhead = cmd_cpu - est_cpu
    out.append(
        figure("analyze derivatives CPU beyond the estimator (longitudinal 60 s 10 Hz)",
               overhead, "s", est_cpu, "<= 1 s", overhead <= 1.0, command_cpu_s=cmd_cpu,
               command_wall_s=_median(jobs, 0), python_pass_cpu_s=py_cpu,
               wrapper_in_run_cpu_s=job_cpu - est_cpu,
               **{**extra, "baseline_method": "estimator (output_error) CPU in-run"})
    )  # fmt: skip
    out.append(
        figure("analyze derivatives command CPU beside python -c pass", cmd_cpu, "s", py_cpu,
               "-", True, **extra)
    )  # fmt: skip
    return out


if __name__ == "__main__":
    run_group("cli", figures, __doc__)
