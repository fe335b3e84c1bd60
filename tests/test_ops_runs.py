"""Runs that end: heartbeat, abandoned runs (kill -9 of `ftdb analyze`), `ftdb runs sweep`."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from datetime import timedelta
from pathlib import Path

import pytest
from sqlalchemy import create_engine, select, update

from ftdb.catalog import Catalog
from ftdb.liveness import Heartbeat, sweep_abandoned
from ftdb.models import AnalysisRun, utcnow
from ftdb.runs import RunRecorder, list_runs
from tests.cli_run import run_cli

REPO = Path(__file__).resolve().parents[1]


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_heartbeat_refreshes_a_running_run(catalog: Catalog) -> None:
    with RunRecorder(catalog, kind="derivatives") as rec:
        with catalog.session() as s:
            run = s.get(AnalysisRun, rec.run_id)
            assert run.pid == os.getpid() and run.host and run.heartbeat_at is not None
            first = run.heartbeat_at
        beat = Heartbeat(catalog.engine, rec.run_id, interval=0.05).start()
        time.sleep(0.4)
        beat.stop()
        with catalog.session() as s:
            assert s.get(AnalysisRun, rec.run_id).heartbeat_at > first
        assert sweep_abandoned(catalog.engine) == []  # this process is alive
    with catalog.session() as s:
        assert s.get(AnalysisRun, rec.run_id).status == "done"


def test_sweep_marks_dead_and_stale_runs(
    catalog: Catalog, capsys: pytest.CaptureFixture[str]
) -> None:
    with catalog.session() as s:
        dead = AnalysisRun(kind="derivatives", status="running", pid=_dead_pid(), host=None)
        far = AnalysisRun(kind="polar", status="running", pid=1, host="elsewhere")
        fresh = AnalysisRun(kind="polar", status="running", pid=1, host="elsewhere")
        s.add_all([dead, far, fresh])
        s.flush()
        ids = dead.id, far.id, fresh.id
    from ftdb.liveness import this_host

    now = utcnow()
    with catalog.session() as s:
        s.execute(update(AnalysisRun).where(AnalysisRun.id == ids[0]).values(host=this_host()))
        s.execute(
            update(AnalysisRun)
            .where(AnalysisRun.id == ids[1])
            .values(heartbeat_at=now - timedelta(minutes=10))
        )
        s.execute(update(AnalysisRun).where(AnalysisRun.id == ids[2]).values(heartbeat_at=now))
    code, out, err = run_cli(capsys, "runs", "sweep", "--json")
    assert code == 0, err
    marked = {r["id"]: r["reason"] for r in json.loads(out)}
    assert set(marked) == {ids[0], ids[1]}
    assert "ended while the run was running" in marked[ids[0]]
    assert "no heartbeat" in marked[ids[1]]
    status = {r["id"]: r["status"] for r in list_runs(catalog)}
    assert status[ids[2]] == "running"
    code, _, err = run_cli(capsys, "runs", "review", str(ids[0]), "accepted")
    assert code == 2 and "abandoned" in err
    code, out, _ = run_cli(capsys, "runs", "list", "--status", "abandoned", "--json")
    assert code == 0 and {r["id"] for r in json.loads(out)} == {ids[0], ids[1]}


def _slow_request(url: str) -> tuple[list[int], str, str]:
    """Maneuvers, model and method of the demo's slowest derivatives run (seconds, not ms)."""
    engine = create_engine(url)
    with engine.connect() as conn:
        rows = conn.execute(
            select(AnalysisRun.parameters, AnalysisRun.method, AnalysisRun.duration_s)
            .where(AnalysisRun.kind == "derivatives", AnalysisRun.status.in_(("done", "warn")))
            .order_by(AnalysisRun.duration_s.desc())
        ).all()
    engine.dispose()
    params, method, _ = rows[0]
    return list(params["maneuvers"]), params["model"], method


def test_kill_9_of_analyze_leaves_an_abandoned_run(demo_catalog, tmp_path: Path) -> None:
    root = tmp_path / "cat"
    shutil.copytree(demo_catalog.root, root, ignore=shutil.ignore_patterns("demo"))
    url = f"sqlite:///{(root / 'catalog.db').as_posix()}"
    env = {**os.environ, "FTDB_URL": url, "FTDB_DATA": (root / "store").as_posix(),
           "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}  # fmt: skip
    env.pop("FTDB_CONFIG", None)
    maneuvers, model, method = _slow_request(url)
    ftdb = [sys.executable, "-c", "from app.cli import main; main()"]
    args = ["analyze", "derivatives", "--maneuvers", ",".join(map(str, maneuvers)),
            "--model", model, "--method", method]  # fmt: skip
    proc = subprocess.Popen([*ftdb, *args], env=env, cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    engine = create_engine(url)
    try:
        run_id = None
        deadline = time.monotonic() + 60
        while run_id is None and proc.poll() is None and time.monotonic() < deadline:
            with engine.connect() as conn:
                run_id = conn.scalar(
                    select(AnalysisRun.id).where(
                        AnalysisRun.status == "running", AnalysisRun.pid == proc.pid
                    )
                )
            time.sleep(0.02)
        assert run_id is not None, f"no running run seen (rc {proc.poll()})"
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        engine.dispose()
    out = subprocess.run([*ftdb, "runs", "list", "--json"], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert out.returncode == 0, out.stderr
    row = next(r for r in json.loads(out.stdout) if r["id"] == run_id)
    assert row["status"] == "abandoned"
    assert f"process {proc.pid}" in row["error"]
