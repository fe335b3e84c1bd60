"""Safe gc: never a file younger than the grace period, nor one of a running ingest (its lease);
the ingest then commits with all its files present. A killed ingest's lease lapses."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import func, select

from ftdb.catalog import Catalog
from ftdb.leases import StoreLeaseHolder, live_leases
from ftdb.models import RecordFile, StoreLease
from ftdb.store import make_table, seconds_to_ns
from ftdb.store_gc import collect_garbage
from tests.cli_run import run_cli
from tests.ingest_fixtures import write_flight

REPO = Path(__file__).resolve().parents[1]

# an ingest that stops before its catalog transaction (its files written, not yet referenced)
# until the test lets it go on; or kills itself there
PAUSED_INGEST = """
import os, pathlib, signal, sys, time
from ftdb.catalog import Catalog
from ingest.pipeline import ingest_path

ready, go, kill = pathlib.Path(sys.argv[3]), pathlib.Path(sys.argv[4]), sys.argv[5] == "kill"
def progress(path, frac, msg):
    if msg == "committing":
        if kill:
            os.kill(os.getpid(), signal.SIGKILL)
        ready.write_text("1")
        t0 = time.time()
        while not go.exists() and time.time() - t0 < 120:
            time.sleep(0.02)

res = ingest_path(Catalog.open(), sys.argv[1], profile=sys.argv[2], progress=progress)
print(res.status, res.record_id)
"""


def _orphan(cat: Catalog, seed: float) -> str:
    t = seconds_to_ns(np.arange(10) / 10.0)
    return cat.store.write(make_table(t, {"a": np.arange(10.0) + seed})).path


def _age(cat: Catalog, key: str, seconds: float) -> None:
    """Make a local file look ``seconds`` old."""
    then = time.time() - seconds
    os.utime(cat.store._full(key), (then, then))


def test_gc_keeps_files_younger_than_the_grace_period(catalog: Catalog, capsys) -> None:
    young, old = _orphan(catalog, 1.0), _orphan(catalog, 2.0)
    _age(catalog, old, 7200.0)
    code, out, err = run_cli(capsys, "store", "gc")  # default grace: 1 h
    assert code == 0, err
    assert f"removed {old}" in out and young not in out and "kept 1" in out
    assert catalog.store.keys() == [young]
    assert run_cli(capsys, "store", "gc", "--grace", "soon")[0] == 2
    code, out, _ = run_cli(capsys, "store", "gc", "--grace", "0", "--dry-run")
    assert code == 0 and f"would remove {young}" in out and catalog.store.keys() == [young]


def test_gc_keeps_the_files_of_a_live_lease_and_removes_them_after(store_catalog) -> None:
    cat = store_catalog
    before = _orphan(cat, 0.0)
    if cat.store.is_local:
        _age(cat, before, 3 * 3600.0)  # written long before the lease
    with StoreLeaseHolder(cat.engine, "test ingest") as lease:
        assert [x.id for x in live_leases(cat.engine)] == [lease.lease_id]
        during = _orphan(cat, 1.0)
        rep = collect_garbage(cat, grace_s=0.0)
        if cat.store.is_local:
            assert rep.removed == [before]
        assert during not in rep.removed and "lease" in rep.kept[during]
        assert cat.store.exists(during)
    with cat.session() as s:
        assert s.scalar(select(func.count()).select_from(StoreLease)) == 0  # released
    assert during in collect_garbage(cat, grace_s=0.0).removed


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_gc_during_an_ingest_deletes_nothing_of_it_and_the_ingest_commits_complete(
    catalog: Catalog, tmp_path: Path, capsys
) -> None:
    csv, prof, _ = write_flight(tmp_path / "d", duration=20.0)
    ready, go = tmp_path / "ready", tmp_path / "go"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    args = [sys.executable, "-c", PAUSED_INGEST, str(csv), str(prof), str(ready), str(go)]
    proc = subprocess.Popen([*args, "wait"], env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        t0 = time.time()
        while not ready.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.time() - t0 < 120
            time.sleep(0.05)
        written = catalog.store.keys()
        assert written  # the ingest's files, not referenced yet
        code, out, err = run_cli(capsys, "store", "gc", "--grace", "0")
        assert code == 0, err
        assert "removed 0 orphan file(s)" in out and "1 writer(s) running (leases)" in out
        assert catalog.store.keys() == written
        go.write_text("1")
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert stdout.split()[0] == "ingested"
    with catalog.session() as s:
        paths = set(s.scalars(select(RecordFile.path)))
        assert s.scalar(select(func.count()).select_from(StoreLease)) == 0
    assert paths and paths <= set(catalog.store.keys())
    code, out, err = run_cli(capsys, "store", "verify", "--all")
    assert code == 0, out + err


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_a_killed_ingests_lease_lapses(catalog: Catalog, tmp_path: Path) -> None:
    csv, prof, _ = write_flight(tmp_path / "d", duration=20.0)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    args = [sys.executable, "-c", PAUSED_INGEST, str(csv), str(prof), "r", "g", "kill"]
    proc = subprocess.run(args, env=env, cwd=tmp_path, capture_output=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    with catalog.session() as s:
        assert s.scalar(select(func.count()).select_from(StoreLease)) == 1  # left behind
    assert live_leases(catalog.engine) == []  # its process is gone: lapsed, and tidied
    orphans = catalog.store.keys()
    assert orphans and sorted(collect_garbage(catalog, grace_s=0.0).removed) == orphans
    with catalog.session() as s:
        assert s.scalar(select(func.count()).select_from(StoreLease)) == 0


def test_a_viewer_may_list_but_not_remove_orphans(catalog: Catalog, capsys, monkeypatch) -> None:
    from ftdb.permissions import os_login
    from ftdb.users import add_user

    if catalog.engine.dialect.name == "postgresql":
        pytest.skip("a PostgreSQL viewer is a database login (tests/test_team_roles.py)")
    key = _orphan(catalog, 3.0)
    add_user(catalog, "gc-viewer", "viewer", login=os_login())
    monkeypatch.setenv("FTDB_USER", "gc-viewer")
    code, out, err = run_cli(capsys, "store", "gc", "--grace", "0")
    assert code != 0 and "gc-viewer (viewer) may not" in err, out + err
    assert catalog.store.keys() == [key]
    code, out, _ = run_cli(capsys, "store", "gc", "--grace", "0", "--dry-run")
    assert code == 0 and f"would remove {key}" in out


def _gc_after_every_write(cat: Catalog, monkeypatch) -> list[list[str]]:
    """Run gc with no grace period right after each store write (what a busy team's
    ``ftdb store gc --grace 0`` can do between a file's write and its row's commit)."""
    removed: list[list[str]] = []
    write = cat.store.write

    def write_then_gc(*args, **kwargs):
        stored = write(*args, **kwargs)
        removed.append(collect_garbage(cat, grace_s=0.0).removed)
        return stored

    monkeypatch.setattr(cat.store, "write", write_then_gc)
    return removed


def test_gc_between_an_analysis_runs_write_and_its_commit_keeps_the_file(
    catalog: Catalog, monkeypatch
) -> None:
    from ftdb.runs import RunRecorder

    removed = _gc_after_every_write(catalog, monkeypatch)
    with RunRecorder(catalog, kind="derivatives", method="oe", model="test") as run:
        t = seconds_to_ns(np.arange(10) / 10.0)
        run.store_path = catalog.store.write(make_table(t, {"a": np.arange(10.0)})).path
        assert [x.purpose for x in live_leases(catalog.engine)] == [f"derivatives run {run.run_id}"]
    assert removed == [[]] and catalog.store.exists(run.store_path)
    assert run.store_path in catalog.referenced_store_keys()
    assert live_leases(catalog.engine) == []  # released after the commit


def test_gc_between_a_compat_checks_write_and_its_commit_keeps_the_file(
    catalog: Catalog, tmp_path: Path, monkeypatch
) -> None:
    from ingest.compatibility import run_on_record
    from ingest.pipeline import ingest_path

    csv, prof, _ = write_flight(tmp_path / "c", duration=30.0)
    sidecar = '{"maneuvers": [{"t_start": 2.0, "t_end": 28.0, "type": "multisine"}]}'
    csv.with_name(csv.stem + ".flight.json").write_text(sidecar)
    res = ingest_path(catalog, csv, profile=prof, config={"compat": "off"})
    assert res.status == "ingested", res.error
    removed = _gc_after_every_write(catalog, monkeypatch)
    run = run_on_record(catalog, int(res.record_id), profile=prof)
    paths = [c["store_path"] for c in run.checks]
    assert paths and all(paths) and removed == [[]] * len(paths)
    assert all(catalog.store.exists(p) for p in paths)
    assert set(paths) <= catalog.referenced_store_keys()
