"""Bulk ingest and batch analyses on Dask distributed (ftdb.parallel): `ftdb ingest --parallel`
on SQLite and PostgreSQL gives the records a serial ingest gives, and `ftdb analyze batch
--scheduler` runs on a separately started scheduler and worker."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sqlalchemy import select

from ftdb.catalog import Catalog
from ftdb.models import Channel, Maneuver, Record
from ftdb.parallel import scheduler_address
from ftdb.settings import load_settings
from tests.cli_run import run_cli
from tests.ingest_fixtures import write_flight

REPO = Path(__file__).resolve().parents[1]


def _summary(catalog: Catalog) -> dict[str, tuple[int, int]]:
    """Per source file: (channels, maneuvers)."""
    with catalog.session() as s:
        out = {}
        for r in s.scalars(select(Record)):
            n_ch = len(s.scalars(select(Channel.id).where(Channel.record_id == r.id)).all())
            n_m = len(s.scalars(select(Maneuver.id).where(Maneuver.record_id == r.id)).all())
            out[r.source_name] = (n_ch, n_m)
    return out


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("dask-flights")
    prof = None
    for i in range(4):
        _, prof, _ = write_flight(root, name=f"par{i}", duration=20.0, seed=i)
    bad = root / "broken.csv"
    bad.write_text("time,alpha\ns,deg\n0,1\n0.1,x\n")
    return root, prof


def test_parallel_ingest_matches_serial(catalog: Catalog, flights, tmp_path: Path, capsys):
    folder, prof = flights
    code, out, err = run_cli(capsys, "ingest", str(folder), "--profile", str(prof),
                             "--parallel", "2", "--json")  # fmt: skip
    assert code == 1  # the broken file fails alone, with its one line
    data = json.loads(out)
    assert (data["ingested"], data["failed"]) == (4, 1)
    assert [Path(r["path"]).name for r in data["results"]] == sorted(
        p.name for p in folder.iterdir() if p.suffix == ".csv"
    )  # the order of the files
    broken = next(r for r in data["results"] if r["status"] == "failed")
    assert "broken.csv" in broken["error"] and "\n" not in broken["error"]
    serial = Catalog(load_settings(url=f"sqlite:///{tmp_path / 's.db'}", data=str(tmp_path / "s")))
    serial.init()
    from ingest.pipeline import ingest_paths

    ingest_paths(serial, [folder], profile=str(prof))
    assert _summary(catalog) == _summary(serial) and len(_summary(catalog)) == 4
    assert catalog.store.keys()  # every record's files are in the store
    code, out, _ = run_cli(capsys, "store", "gc", "--grace", "0", "--json")
    assert code == 0 and not json.loads(out).get("removed")  # no orphans left by workers


def test_scheduler_must_be_an_address(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FTDB_SCHEDULER", "myhost:8786")
    with pytest.raises(ValueError, match="tcp://HOST:8786"):
        scheduler_address()
    assert scheduler_address("tcp://127.0.0.1:1") == "tcp://127.0.0.1:1"
    monkeypatch.delenv("FTDB_SCHEDULER")
    assert scheduler_address() is None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def scheduler(tmp_path: Path):
    """A `dask scheduler` and one `dask worker` process on 127.0.0.1, as a team would run."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    sched = subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port),
                              "--dashboard-address", ":0"], env=env, cwd=tmp_path,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    work = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                             "--nthreads", "1", "--nworkers", "1", "--no-dashboard"], env=env,
                            cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        from distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(address, timeout="5s") as c:
                    if c.scheduler_info()["workers"]:
                        break
            except OSError:
                pass
            if time.time() > deadline:
                pytest.fail("dask scheduler/worker did not start in 60 s")
            time.sleep(0.5)
        yield address
    finally:
        for p in (work, sched):
            p.terminate()
            p.wait(timeout=30)


def test_batch_on_a_running_scheduler(catalog: Catalog, scheduler: str, capsys) -> None:
    from analysis.jobs.batch import run_batch
    from tests.test_estimation_batch import fill_batch_catalog

    aero = fill_batch_catalog(catalog)
    res = run_batch(catalog, [1, 2], scheduler=scheduler, fixed={"CLq": aero.CLq})
    assert (res.n_done, res.n_failed, res.workers) == (2, 0, 1)
    assert {i.worker for i in res.items} != {os.getpid()}  # run by the scheduler's worker
    code, out, err = run_cli(capsys, "analyze", "batch", "-m", "1", "--scheduler", scheduler,
                             "--json")  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["done"] == 1
