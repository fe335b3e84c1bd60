"""Concurrent writers: one flight, aircraft or user row whoever creates it first, two `ftdb
init` at once, and a one-line hint when SQLite stays locked."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from sqlalchemy import func, select

from ftdb import migrate
from ftdb.catalog import Catalog, DatabaseLocked, RequestError
from ftdb.models import Flight, User
from ftdb.settings import load_settings
from tests.cli_run import run_cli

REPO = Path(__file__).resolve().parents[1]
AIRCRAFT = {"name": "ops-jet", "geometry": {"s": 20.0, "b": 9.0, "cbar": 2.4}}


def _together(n: int, work) -> list:
    """Run ``work(i)`` in n threads started at once; results (or exceptions) by index."""
    barrier = threading.Barrier(n)
    out: list = [None] * n

    def run(i: int) -> None:
        barrier.wait()
        try:
            out[i] = work(i)
        except Exception as exc:  # noqa: BLE001 - returned to the test
            out[i] = exc

    threads = [threading.Thread(target=run, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    return out


def _catalogs(url: str, data: str, n: int) -> list[Catalog]:
    """n catalogs, each with its connection open already (a SQLite connection's set-up waits
    for a writer: opened inside the race it would serialise the writers)."""
    cats = [Catalog(load_settings(url=url, data=data)) for _ in range(n)]
    for cat in cats:
        with cat.session() as s:
            s.execute(select(1))
    return cats


def test_two_writers_of_a_new_sortie_share_one_flight(catalog: Catalog) -> None:
    catalog.add_aircraft(dict(AIRCRAFT))
    cats = _catalogs(catalog.settings.url, catalog.settings.data, 2)

    def ingest_like(i: int) -> int:
        with cats[i].session() as s:
            ac = cats[i].aircraft(s, "ops-jet")
            fl = cats[i].get_or_create_flight(s, ac, "S-42", notes=f"writer {i}", meta={"i": i})
            time.sleep(0.4)  # the transaction stays open: the other writer races it
            return fl.id

    ids = _together(2, ingest_like)
    for c in cats:
        c.close()
    assert all(isinstance(i, int) for i in ids), ids
    assert ids[0] == ids[1]
    with catalog.session() as s:
        assert s.scalar(select(func.count()).select_from(Flight)) == 1
        flight = s.scalar(select(Flight))
        assert flight.meta == {"i": int(flight.notes.split()[-1])}  # one writer's fields


def test_two_first_commands_of_a_new_user_share_one_row(catalog: Catalog) -> None:
    cats = _catalogs(catalog.settings.url, catalog.settings.data, 2)

    def first_use(i: int) -> int:
        with cats[i].session() as s:
            user = cats[i].get_user(s, "new-engineer")
            time.sleep(0.4)
            return user.id

    ids = _together(2, first_use)
    for c in cats:
        c.close()
    assert all(isinstance(i, int) for i in ids) and ids[0] == ids[1], ids
    with catalog.session() as s:
        n = s.scalar(select(func.count()).select_from(User).where(User.name == "new-engineer"))
    assert n == 1


def test_two_aircraft_adds_one_wins_the_other_is_told(catalog: Catalog) -> None:
    cats = _catalogs(catalog.settings.url, catalog.settings.data, 2)
    res = _together(2, lambda i: cats[i].add_aircraft(dict(AIRCRAFT)))
    for c in cats:
        c.close()
    ok = [r for r in res if isinstance(r, int)]
    refused = [r for r in res if isinstance(r, RequestError)]
    assert len(ok) == 1 and len(refused) == 1, res
    assert "exists" in str(refused[0])


def test_two_inits_at_once_both_succeed(db_url: str, tmp_path: Path) -> None:
    env = {**os.environ, "FTDB_URL": db_url, "FTDB_DATA": (tmp_path / "store").as_posix(),
           "PYTHONPATH": str(REPO), "FTDB_USER": "tester"}  # fmt: skip
    env.pop("FTDB_CONFIG", None)
    cmd = [sys.executable, "-c", "from app.cli import main; main()", "init"]
    procs = [
        subprocess.Popen(
            cmd, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )  # fmt: skip
        for _ in range(2)
    ]
    results = [(p.wait(timeout=120), *p.communicate()) for p in procs]
    assert all(rc == 0 for rc, _, _ in results), results
    cat = Catalog(load_settings(url=db_url, data=(tmp_path / "store").as_posix()))
    assert migrate.is_current(cat.engine)
    cat.close()


def test_sqlite_lock_timeout_is_one_line_with_advice(
    settings_env: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    if not settings_env.startswith("sqlite"):
        pytest.skip("SQLite's lock")
    import sqlite3

    import ftdb.db

    assert run_cli(capsys, "init")[0] == 0
    monkeypatch.setattr(ftdb.db, "SQLITE_BUSY_TIMEOUT_MS", 200)
    aircraft = tmp_path / "jet.toml"
    aircraft.write_text('name = "ops-jet"\n[geometry]\ns = 20.0\nb = 9.0\ncbar = 2.4\n')
    holder = sqlite3.connect(settings_env.removeprefix("sqlite:///"), timeout=1)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        code, _, err = run_cli(capsys, "aircraft", "add", str(aircraft))
        cat = Catalog(load_settings())
        with pytest.raises(DatabaseLocked, match="use PostgreSQL for concurrent writers"):
            cat.add_aircraft(dict(AIRCRAFT))  # the API (ingest, dashboard) says the same
        cat.close()
    finally:
        holder.rollback()
        holder.close()
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "database is locked" in lines[0] and "use PostgreSQL for concurrent writers" in lines[0]
