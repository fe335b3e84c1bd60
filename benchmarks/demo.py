"""Demo benchmark: `ftdb demo` and `ftdb demo --quick`, wall and CPU time, against the code of
an earlier commit run in the same benchmark run.

Each demo runs in its own subprocess (``python -c "from app.cli import main; main()" demo
--json``) on a fresh SQLite catalog in a temporary folder: wall time from a monotonic clock,
CPU time (user + system of the process and every worker process it waited for) from
``os.wait4``, the load average before each run. The baseline is the same command run from a
``git worktree`` of ``--baseline`` (default ``BASELINE_COMMIT``, the sequential demo), once
per demo size, alternating with the current code's runs; medians over ``--runs`` runs of the
current code. The stage figures (wall-clock span of each step, and the summed time of its
tasks) come from the demo's own ``--json`` summary.

Writes benchmarks/results/demo.json (``--quick``: only the quick demo, demo_quick.json):
``{"figures": [{"name", "value", "unit", "baseline", "ratio", "target", "met"}], ...}``.

Usage: python benchmarks/demo.py [--quick] [--runs N] [--baseline COMMIT]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

from benchmarks._common import figure, write_results  # noqa: E402

BASELINE_COMMIT = "8b3e927"  # the demo before its steps ran in parallel
TARGETS = {"full": 90.0, "quick": 20.0}  # wall [s]
CLI = "from app.cli import main; main()"


def run_demo(code_dir: Path, quick: bool, work: Path) -> dict[str, Any]:
    """One demo from the code in ``code_dir`` on a fresh catalog under ``work``: wall [s],
    CPU [s], the load average before it, and its JSON summary's timings."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("FTDB_")}
    env.update(
        PYTHONPATH=str(code_dir),
        FTDB_URL=f"sqlite:///{(work / 'catalog.db').as_posix()}",
        FTDB_DATA=str(work / "store"),
        OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
    )  # fmt: skip
    args = [sys.executable, "-c", CLI, "demo", "--json", "--data-dir", str(work / "demo")]
    if quick:
        args.append("--quick")
    load = os.getloadavg()[0]
    t0 = time.monotonic()
    with open(work / "stdout.json", "wb") as out, open(work / "stderr.txt", "wb") as err:
        proc = subprocess.Popen(args, cwd=work, env=env, stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - t0
    if status != 0:
        tail = (work / "stderr.txt").read_text(errors="replace")[-2000:]
        raise RuntimeError(f"demo from {code_dir} failed (status {status}):\n{tail}")
    summary = json.loads((work / "stdout.json").read_text())
    runs = summary.get("runs") or []
    return {
        "wall_s": wall,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "load_1min": load,
        "timings": summary.get("timings", {}),
        "task_s": summary.get("task_s", {}),
        "maneuvers": summary.get("maneuvers"),
        "runs": len(runs),
        "status": {k: sum(r.get("status") == k for r in runs) for k in ("done", "warn", "failed")},
    }


def baseline_tree(commit: str, where: Path) -> Path:
    """A detached git worktree of ``commit`` at ``where``."""
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(where), commit],
                   check=True, capture_output=True)  # fmt: skip
    return where


def measure(size: str, runs: int, base: Path, tmp: Path) -> tuple[list[dict], dict[str, Any]]:
    """``runs`` runs of the current code and one of the baseline, alternating."""
    quick = size == "quick"
    cur: list[dict[str, Any]] = []
    old: dict[str, Any] = {}
    for i in range(runs):
        cur.append(run_demo(REPO, quick, tmp / f"{size}-{i}"))
        print(f"{size} run {i + 1}: {cur[-1]['wall_s']:.1f} s wall, {cur[-1]['cpu_s']:.1f} s CPU, "
              f"load {cur[-1]['load_1min']:.2f}", flush=True)  # fmt: skip
        if i == 0:
            old = run_demo(base, quick, tmp / f"{size}-baseline")
            print(f"{size} baseline: {old['wall_s']:.1f} s wall, {old['cpu_s']:.1f} s CPU, "
                  f"load {old['load_1min']:.2f}", flush=True)  # fmt: skip
    return cur, old


def figures_for(size: str, cur: list[dict], old: dict[str, Any]) -> list[dict[str, Any]]:
    """Wall and CPU medians against the baseline; each step's median span and task time."""
    med = {k: statistics.median(r[k] for r in cur) for k in ("wall_s", "cpu_s", "load_1min")}
    target = TARGETS[size]
    name = "demo" if size == "full" else "demo_quick"
    out = [
        figure(f"{name}_wall", med["wall_s"], "s", old["wall_s"], f"<= {target:g} s",
               med["wall_s"] <= target, runs=[r["wall_s"] for r in cur],
               load_1min=[r["load_1min"] for r in cur], baseline_load_1min=old["load_1min"]),
        figure(f"{name}_cpu", med["cpu_s"], "s", old["cpu_s"], "not above the baseline's",
               med["cpu_s"] <= old["cpu_s"], runs=[r["cpu_s"] for r in cur]),
        figure(f"{name}_analysis_runs", float(cur[-1]["runs"]), "runs", float(old["runs"]),
               "as many as the baseline, same statuses",
               cur[-1]["runs"] == old["runs"] and cur[-1]["status"] == old["status"],
               status=cur[-1]["status"], baseline_status=old["status"],
               maneuvers=cur[-1]["maneuvers"], baseline_maneuvers=old["maneuvers"]),
    ]  # fmt: skip
    for key in sorted(cur[0]["timings"]):
        if key == "total_s":
            continue
        value = statistics.median(r["timings"].get(key, 0.0) for r in cur)
        base = old["timings"].get(key)
        out.append(figure(f"{name}_span_{key}", value, "s", base, "information (steps overlap)",
                          True))  # fmt: skip
    for key in sorted(cur[0]["task_s"]):
        value = statistics.median(r["task_s"].get(key, 0.0) for r in cur)
        base = (old.get("task_s") or {}).get(key)  # None: the baseline does not report it
        out.append(figure(f"{name}_tasks_{key}", value, "s", base,
                          "information (summed over workers)", True))  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only the quick demo")
    ap.add_argument("--runs", type=int, default=3, help="runs of the current code per size")
    ap.add_argument("--baseline", default=BASELINE_COMMIT, help="commit of the baseline")
    opts = ap.parse_args()
    t0 = time.monotonic()
    tmp = Path(tempfile.mkdtemp(prefix="ftdb-bench-demo-"))
    sizes = ("quick",) if opts.quick else ("quick", "full")
    figs: list[dict[str, Any]] = []
    try:
        base = baseline_tree(opts.baseline, tmp / "baseline-tree")
        for size in sizes:
            cur, old = measure(size, opts.runs, base, tmp)
            figs += figures_for(size, cur, old)
    finally:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force",
                        str(tmp / "baseline-tree")], capture_output=True)  # fmt: skip
        shutil.rmtree(tmp, ignore_errors=True)
    write_results(
        "demo_quick" if opts.quick else "demo",
        figs,
        quick=opts.quick,
        baseline_commit=opts.baseline,
        cpu_count=os.cpu_count(),
        wall_time_s=time.monotonic() - t0,
        load_average_end=os.getloadavg(),
        note="the machine's cores are shared with other work; wall times include its load, "
        "CPU times much less so",
    )


if __name__ == "__main__":
    main()
