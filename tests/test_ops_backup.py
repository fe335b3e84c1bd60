"""`ftdb backup` / `ftdb restore`: a round trip on the backend under test (SQLite online
backup, pg_dump/pg_restore on PostgreSQL) with row counts, a run's estimates and the store
files (by SHA-256) equal; refusals leave the target as it was."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from sqlalchemy.engine import make_url

from ftdb.backup import MANIFEST, table_counts
from ftdb.catalog import Catalog
from ftdb.runs import RunRecorder, run_summary
from ftdb.settings import load_settings
from tests.cli_run import run_cli
from tests.conftest import throwaway_database

AIRCRAFT = {"name": "ops-jet", "geometry": {"s": 20.0, "b": 9.0, "cbar": 2.4}}


@pytest.fixture
def second_url(db_url: str, tmp_path: Path) -> Iterator[str]:
    """Another empty database on the same backend (the restore target)."""
    if db_url.startswith("sqlite"):
        yield f"sqlite:///{(tmp_path / 'restored.db').as_posix()}"
        return
    with throwaway_database(make_url(db_url).set(database="postgres"), "ftdb_r") as url:
        yield url


def _fill(cat: Catalog) -> int:
    """An aircraft and a run with estimates and a store file of its time histories."""
    cat.add_aircraft(dict(AIRCRAFT))
    t = np.arange(0, 2_000_000_000, 10_000_000, dtype=np.int64)
    frame = pa.table({"time": t, "q": np.sin(t / 1e9), "q_model": np.sin(t / 1e9) * 0.98})
    stored = cat.store.write(frame)
    with RunRecorder(cat, kind="derivatives", method="oe", model="short_period") as run:
        run.add_estimate("Cmq", -12.5, 0.4)
        run.add_estimate("Cma", -0.61, 0.01)
        run.store_path = stored.path
    return int(run.run_id)


def _point(monkeypatch: pytest.MonkeyPatch, url: str, store: Path) -> None:
    monkeypatch.setenv("FTDB_URL", url)
    monkeypatch.setenv("FTDB_DATA", store.as_posix())


def _counts(url: str) -> dict[str, int]:
    cat = Catalog(load_settings(url=url, data="unused-store"))
    with cat.engine.connect() as conn:
        counts = table_counts(conn)
    cat.close()
    return counts


def test_backup_restore_round_trip(
    catalog: Catalog, second_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    run_id = _fill(catalog)
    before = run_summary(catalog, run_id)
    folder = tmp_path / "backup"
    code, out, err = run_cli(capsys, "backup", str(folder), "--with-store", "--json")
    assert code == 0, err
    summary = json.loads(out)
    manifest = json.loads((folder / MANIFEST).read_text())
    assert summary["tables"] == manifest["tables"] == _counts(catalog.settings.url)
    assert summary["store_files"] == 1 and not summary["missing"]
    (key, info), = manifest["store_files"].items()  # fmt: skip
    assert hashlib.sha256((folder / "store" / key).read_bytes()).hexdigest() == info["sha256"]
    assert not list(tmp_path.glob("backup.partial-*"))

    code, _, err = run_cli(capsys, "backup", str(folder))
    assert code == 2 and "not an empty folder" in err

    store2 = tmp_path / "store2"
    _point(monkeypatch, second_url, store2)
    code, out, err = run_cli(capsys, "restore", str(folder))
    assert code == 0, err
    assert "store files verified" in out
    code, _, err = run_cli(capsys, "init")  # grants (PostgreSQL), schema: as the restore says
    assert code == 0, err
    assert _counts(second_url) == manifest["tables"]
    restored = Catalog(load_settings(url=second_url, data=store2.as_posix()))
    after = run_summary(restored, run_id)
    assert after["estimates"] == before["estimates"]
    assert after["parameters"] == before["parameters"] and after["status"] == "done"
    assert hashlib.sha256((store2 / key).read_bytes()).hexdigest() == info["sha256"]
    restored.close()

    code, _, err = run_cli(capsys, "restore", str(folder))  # not empty now
    assert code == 2 and "not empty" in err and "--force" in err
    code, _, err = run_cli(capsys, "restore", str(folder), "--force")
    assert code == 0, err
    assert _counts(second_url) == manifest["tables"]


def test_restore_refuses_without_the_store_files(
    catalog: Catalog, second_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    _fill(catalog)
    folder = tmp_path / "backup"
    assert run_cli(capsys, "backup", str(folder))[0] == 0  # manifest only, no files
    _point(monkeypatch, second_url, tmp_path / "empty-store")
    code, _, err = run_cli(capsys, "restore", str(folder))
    assert code == 1 and "neither in" in err and "--with-store" in err
    assert _counts(second_url) == {}  # nothing was restored

    damaged = tmp_path / "backup2"
    _point(monkeypatch, catalog.settings.url, Path(catalog.settings.data))
    assert run_cli(capsys, "backup", str(damaged), "--with-store")[0] == 0
    (stored,) = (damaged / "store").rglob("*.parquet")
    data = bytearray(stored.read_bytes())
    data[len(data) // 2] ^= 0xFF
    stored.write_bytes(bytes(data))
    _point(monkeypatch, second_url, tmp_path / "empty-store")
    code, _, err = run_cli(capsys, "restore", str(damaged))
    assert code == 1 and "damaged" in err


def test_backup_of_postgres_needs_pg_dump(monkeypatch: pytest.MonkeyPatch) -> None:
    import ftdb.backup as backup

    monkeypatch.setattr(backup.shutil, "which", lambda name: None)
    monkeypatch.setattr(backup.glob, "glob", lambda pattern: [])
    with pytest.raises(backup.BackupError, match="pg_dump not found"):
        backup.pg_tool("pg_dump")
