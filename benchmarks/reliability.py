"""Reliability: damaged files, kill -9 at random points, and a mixed concurrent load.

Three parts, each ending with the same consistency check of the catalog and its store
(every record's files present and verified by ``ftdb store verify --all``, no orphan file
after ``ftdb store gc``, no ``running`` run without a live process after ``ftdb runs sweep``):

1. fuzz: every reader's sample files (written by the formats' own libraries, plus the shared
   sample files when present) damaged four ways, read by their readers; a subset also goes
   through the whole ingest. An outcome is a result or one error line; anything else (a
   traceback, a message over several lines) counts as a defect.
2. kills: ``ftdb ingest`` and ``ftdb analyze derivatives`` processes SIGKILLed at random
   moments; afterwards the file ingests exactly once and the killed runs end ``abandoned``.
3. load: on PostgreSQL (``--pg URL`` of a server where throwaway databases may be created,
   default the local one), writers ingesting their own files, a gc loop, an analysis loop and
   dashboard-style readers at once for 300 s; the same on SQLite for 60 s.

``--quick``: 2 damaged copies per file (the kinds of damage rotate over the files), 4 kills,
the loads 10 s and 8 s with 2 writers and 4 readers (every part and its consistency check
kept).

Figures go to benchmarks/results/reliability.json (reliability_quick.json with --quick).
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks._common import figure, run_group  # noqa: E402

FTDB = [sys.executable, "-c", "from app.cli import main; main()"]


def _env(url: str, data: str) -> dict[str, str]:
    return {
        **os.environ,
        "PYTHONPATH": str(REPO),
        "FTDB_URL": url,
        "FTDB_DATA": data,
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
    }


def ftdb(env: dict[str, str], *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*FTDB, *args], env=env, capture_output=True, text=True, timeout=timeout, cwd=REPO
    )


def _json(proc: subprocess.CompletedProcess) -> Any:
    try:
        return json.loads(proc.stdout or "null")
    except json.JSONDecodeError:
        return None


def consistency(env: dict[str, str]) -> dict[str, Any]:
    """Store verify, gc and runs sweep through the CLI; counts of what each found."""
    verify = ftdb(env, "store", "verify", "--all", "--json")
    found = _json(verify)
    problems = found.get("problems") if isinstance(found, dict) else None
    gc = ftdb(env, "store", "gc", "--grace", "0", "--json")
    removed = _json(gc)  # {"removed": [...], "kept": {...}, "leases": [...]}
    sweep = ftdb(env, "runs", "sweep", "--json")
    listed = ftdb(env, "runs", "list", "--json")
    runs = _json(listed)
    running = (
        [r for r in runs if isinstance(r, dict) and r.get("status") == "running"]
        if listed.returncode == 0 and isinstance(runs, list)
        else None
    )
    tracebacks = sum("Traceback" in p.stderr for p in (verify, gc, sweep))
    return {
        "verify_rc": verify.returncode,
        "damaged_or_missing": len(problems) if isinstance(problems, list) else -1,
        "orphans_removed": len(removed["removed"]) if isinstance(removed, dict) else -1,
        "stuck_runs": len(running) if running is not None else -1,  # -1: could not list
        "tracebacks": tracebacks,
    }


# ----------------------------------------------------------------------------- 1. fuzz


def fuzz(root: Path, per_file: int, ingest_every: int) -> dict[str, Any]:
    from tests.fuzz_files import damaged_files, read_outcome, sources
    from tests.readers_samples import SHARED_FORMATS

    files = sources(root / "src", SHARED_FORMATS)
    outcomes = []
    ingest_dir = root / "ingest"
    ingest_dir.mkdir()
    t0 = time.perf_counter()
    for i, (path, fmt, kind) in enumerate(damaged_files(files, root / "bad", per_file)):
        outcomes.append(read_outcome(path, fmt, kind))
        if i % ingest_every == 0:
            shutil.copy(path, ingest_dir / path.name)
    read_s = time.perf_counter() - t0
    defects = [f"{o.fmt} {o.kind} {o.path.name}: {o.message[:200]}" for o in outcomes
               if o.status == "defect"]  # fmt: skip
    env = _env(f"sqlite:///{root / 'fuzz.db'}", str(root / "store"))
    ftdb(env, "init")
    ing = ftdb(env, "ingest", str(ingest_dir), "--json", timeout=1800)
    lines = [ln for ln in ing.stderr.splitlines() if ln.strip()]
    ingest_tracebacks = ing.stderr.count("Traceback")
    return {
        "files": len(outcomes),
        "errors": sum(o.status == "error" for o in outcomes),
        "read": sum(o.status == "read" for o in outcomes),
        "defects": defects,
        "read_s": read_s,
        "ingested_files": len(list(ingest_dir.iterdir())),
        "ingest_rc": ing.returncode,
        "ingest_tracebacks": ingest_tracebacks,
        "ingest_error_lines": len(lines),
        "consistency": consistency(env),
    }


# ----------------------------------------------------------------------------- 2. kills

KILL_INGEST = """
import os, random, signal, sys
from ftdb.catalog import Catalog
from ingest.pipeline import ingest_path
at = float(sys.argv[3])
def progress(path, frac, msg):
    if frac >= at or msg == "committing" and at > 0.99:
        os.kill(os.getpid(), signal.SIGKILL)
ingest_path(Catalog.open(), sys.argv[1], profile=sys.argv[2], progress=progress,
            config={"chunk_rows": "500"})
"""


def kills(root: Path, n: int, seed: int = 0) -> dict[str, Any]:
    from tests.ingest_fixtures import write_flight

    rng = random.Random(seed)
    env = _env(f"sqlite:///{root / 'kill.db'}", str(root / "store"))
    # a catalog with analysable maneuvers: the quick demo's flights, without its analyses
    demo = ftdb(env, "demo", "--quick", "--no-analyses", "--data-dir", str(root / "demo"))
    if demo.returncode != 0:
        raise RuntimeError(f"quick demo failed: {demo.stderr.strip()[-300:]}")
    killed = {"ingest": 0, "analysis": 0}
    not_killed = 0
    files = []
    for i in range(max(1, n // 2)):
        csv, prof, _ = write_flight(root / f"f{i}", name=f"kill{i}", duration=30.0, seed=i)
        files.append((csv, prof))
        at = rng.uniform(0.05, 1.0)
        p = subprocess.run(
            [sys.executable, "-c", KILL_INGEST, str(csv), str(prof), f"{at:.3f}"],
            env=env, capture_output=True, text=True, timeout=300, cwd=REPO,
        )  # fmt: skip
        if p.returncode == -signal.SIGKILL:
            killed["ingest"] += 1
        else:
            not_killed += 1
    reruns = [ftdb(env, "ingest", str(c), "--profile", str(p), "--json") for c, p in files]
    rerun_failures = sum(r.returncode != 0 for r in reruns)
    again = [_json(ftdb(env, "ingest", str(c), "--profile", str(p), "--json")) for c, p in files]
    duplicates = sum(
        1
        for a in again
        for row in (a if isinstance(a, list) else [a])
        if isinstance(row, dict) and row.get("status") == "ingested"
    )
    mans = _json(ftdb(env, "maneuvers", "query", "-t", "short_period", "--json")) or []
    ids = [m["id"] for m in mans if isinstance(m, dict) and "id" in m]
    for _ in range(n - n // 2):
        if not ids:
            break
        mid = rng.choice(ids)
        proc = subprocess.Popen(
            [*FTDB, "analyze", "derivatives", "-m", str(mid), "--json"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO,
        )  # fmt: skip
        time.sleep(rng.uniform(0.8, 4.0))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            killed["analysis"] += 1
        else:
            not_killed += 1
        proc.wait()
    return {
        "kills": killed,
        "not_killed": not_killed,
        "rerun_failures": rerun_failures,
        "duplicates": duplicates,
        "consistency": consistency(env),
    }


# ----------------------------------------------------------------------------- 3. load


def load(root: Path, pg: str | None, seconds: float, quick: bool = False) -> dict:
    """The mixed load for ``seconds``: 4 writers and 8 readers (``quick``: 2 and 4)."""
    from benchmarks._load import mixed_load

    return mixed_load(root, pg, seconds, env_of=_env, ftdb=ftdb, consistency=consistency,
                      writers=2 if quick else 4, readers=4 if quick else 8)  # fmt: skip


def _found(n: int) -> int:
    return n if n >= 0 else 1


def figures(quick: bool, pg: str, root: Path) -> tuple[list[dict], dict[str, Any]]:
    """The three parts in the scratch folder ``root``; (figures, {"parts": their details})."""
    part_s: dict[str, float] = {}  # wall seconds per part
    t0 = time.perf_counter()
    fz = fuzz(root / "fuzz", per_file=2 if quick else 12, ingest_every=6 if quick else 4)
    print(f"fuzz: {fz['files']} files, {len(fz['defects'])} defects", flush=True)
    part_s["fuzz"], t0 = time.perf_counter() - t0, time.perf_counter()
    kl = kills(root / "kill", n=4 if quick else 24)
    print(f"kills: {kl['kills']}, consistency {kl['consistency']}", flush=True)
    part_s["kills"], t0 = time.perf_counter() - t0, time.perf_counter()
    ls = load(root / "load-sqlite", None, 8.0 if quick else 60.0, quick)
    print(f"load on SQLite: {ls['ingested']} ingested, {ls['lost']} lost", flush=True)
    part_s["load_sqlite"], t0 = time.perf_counter() - t0, time.perf_counter()
    ld = load(root / "load", pg, 10.0 if quick else 300.0, quick)
    part_s["load"] = time.perf_counter() - t0
    c_all = [fz["consistency"], kl["consistency"], ls["consistency"], ld["consistency"]]
    n_kills = sum(kl["kills"].values())
    tracebacks = (
        len(fz["defects"]) + fz["ingest_tracebacks"] + ld["tracebacks"] + ls["tracebacks"]
        + sum(c["tracebacks"] for c in c_all)
    )  # fmt: skip
    # a check that could not run (-1) counts as a finding, never as "none found"
    lost = max(ld["lost"], 0) + max(ls["lost"], 0)
    lost += sum(_found(c["damaged_or_missing"]) for c in c_all)
    stuck = sum(_found(c["stuck_runs"]) for c in c_all)
    figs = [
        figure("fuzzed files", fz["files"], "files", None, ">= 200 (full)",
               quick or fz["files"] >= 200, errors=fz["errors"], read=fz["read"]),
        figure("tracebacks", tracebacks, "count", None, "0", tracebacks == 0,
               defects=fz["defects"][:10]),
        figure("kill points", n_kills, "kills", None, ">= 20 (full)", quick or n_kills >= 20,
               by_kind=kl["kills"], not_killed=kl["not_killed"]),
        figure("lost or corrupted records", lost, "count", None, "0", lost == 0,
               rerun_failures=kl["rerun_failures"], duplicates=kl["duplicates"]),
        figure("stuck runs", stuck, "count", None, "0", stuck == 0),
        figure("mixed load p95 page time", ld["page_p95_s"] or float("nan"), "s",
               ld["page_median_s"], "reported (baseline: median)", ld["page_p95_s"] is not None,
               writers=ld["writers"], readers=ld["readers"], seconds=ld["seconds"],
               ingested=ld["ingested"], writer_errors=ld["writer_errors"],
               analysis_runs=ld["analysis_runs"]),
        figure("mixed load on SQLite: p95 page time", ls["page_p95_s"] or float("nan"), "s",
               ls["page_median_s"], "reported (baseline: median)", ls["page_p95_s"] is not None,
               ingested=ls["ingested"], writer_errors=ls["writer_errors"],
               analysis_runs=ls["analysis_runs"]),
    ]  # fmt: skip
    return figs, {"parts": {"fuzz": fz, "kills": kl, "load": ld, "load_sqlite": ls},
                  "part_wall_s": part_s}  # fmt: skip


if __name__ == "__main__":
    run_group("reliability", figures, __doc__, pg=True, scratch="ftdb-reliability-",
              quick_help="the same kinds, smaller, < 1 min")  # fmt: skip
