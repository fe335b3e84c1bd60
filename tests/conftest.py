"""Shared fixtures: a fresh catalog on the backend under test, and the shared sample files.

The backend comes from ``FTDB_TEST_DB``: unset or ``sqlite`` gives a SQLite file in a temporary
folder per test; a PostgreSQL admin URL (e.g. ``postgresql://postgres@127.0.0.1:5432/postgres``)
gives a throwaway database per test, dropped afterwards.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import URL, make_url

from ftdb.catalog import Catalog
from ftdb.settings import load_settings

REPO = Path(__file__).resolve().parents[1]
SHARED_FORMATS = REPO.parent / "shared" / "fixtures" / "formats"


def backend() -> str:
    """'sqlite' or 'postgresql', from FTDB_TEST_DB."""
    value = os.environ.get("FTDB_TEST_DB", "sqlite")
    return "sqlite" if value == "sqlite" else make_url(value).get_backend_name()


@contextlib.contextmanager
def throwaway_database(admin: str | URL, prefix: str = "ftdb_t") -> Iterator[str]:
    """A new empty PostgreSQL database named ``PREFIX_<random>`` on the server of ``admin``
    (a URL whose database may create others); yields its URL, drops it (WITH FORCE) after."""
    admin_url = make_url(admin).set(drivername="postgresql+psycopg")
    name = f"{prefix}_{uuid.uuid4().hex[:12]}"
    engine = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    with engine.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield admin_url.set(database=name).render_as_string(hide_password=False)
    finally:
        with engine.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        engine.dispose()


@pytest.fixture
def db_url(tmp_path: Path) -> Iterator[str]:
    """The URL of an empty catalog database on the backend under test."""
    value = os.environ.get("FTDB_TEST_DB", "sqlite")
    if value == "sqlite":
        yield f"sqlite:///{(tmp_path / 'catalog.db').as_posix()}"
        return
    with throwaway_database(value) as url:
        yield url


@pytest.fixture
def settings_env(db_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """Point FTDB_URL / FTDB_DATA at the test catalog and a store folder; returns the URL."""
    monkeypatch.setenv("FTDB_URL", db_url)
    monkeypatch.setenv("FTDB_DATA", (tmp_path / "store").as_posix())
    monkeypatch.setenv("FTDB_USER", "tester")
    monkeypatch.delenv("FTDB_CONFIG", raising=False)
    monkeypatch.chdir(tmp_path)
    return db_url


@pytest.fixture
def catalog(settings_env: str) -> Iterator[Catalog]:
    """An initialised (migrated to head) catalog with an empty store."""
    cat = Catalog(load_settings())
    cat.init()
    yield cat
    cat.close()


@pytest.fixture
def shared_formats() -> Path:
    """The folder of sample files written by other tools; skips when absent."""
    if not SHARED_FORMATS.is_dir():
        pytest.skip("../shared/fixtures/formats is not present")
    return SHARED_FORMATS


def _share(value: str) -> tuple[int, int]:
    k, _, n = value.partition("/")
    if not (k.isdigit() and n.isdigit() and int(k) < int(n)):
        raise pytest.UsageError(f"FTDB_TEST_SHARE={value!r}: give K/N with 0 <= K < N")
    return int(k), int(n)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Which tests this process runs. With FTDB_TEST_ONLY_DB=1 only the tests that use a
    catalog database (CI runs them on SQLite and on PostgreSQL). With FTDB_TEST_SHARE=K/N the
    tests that use no catalog database are split by module into N shares and only share K
    runs here (CI's two processes each take one, besides their database tests). Unset: all."""
    only_db = os.environ.get("FTDB_TEST_ONLY_DB") == "1"
    share = os.environ.get("FTDB_TEST_SHARE")
    if not only_db and not share:
        return
    modules = sorted({i.nodeid.split("::")[0] for i in items})
    if share:
        k, n = _share(share)
        mine = {m for j, m in enumerate(modules) if j % n == k}
    else:  # only the database tests
        mine = set()
    keep, drop = [], []
    for i in items:
        uses_db = "db_url" in getattr(i, "fixturenames", ())
        (keep if uses_db or i.nodeid.split("::")[0] in mine else drop).append(i)
    if drop:
        config.hook.pytest_deselected(items=drop)
    items[:] = keep


@dataclass(frozen=True)
class DemoCatalog:
    """A catalog built once per test session by ``ftdb demo --quick`` (SQLite)."""

    root: Path
    url: str
    data: str
    demo_dir: Path
    summary: dict


@pytest.fixture(scope="session")
def demo_catalog(tmp_path_factory: pytest.TempPathFactory) -> DemoCatalog:
    """The quick demo: simulated files, catalog, ingest, maneuvers, test points, analyses.

    Shared by the tests that need a realistic catalog; copy ``root`` before changing it."""
    from app.demo import run_demo

    root = tmp_path_factory.mktemp("demo-catalog")
    url = f"sqlite:///{(root / 'catalog.db').as_posix()}"
    data = (root / "store").as_posix()
    cat = Catalog(load_settings(url=url, data=data))
    summary = run_demo(cat, root / "demo", quick=True, say=lambda _msg: None)
    cat.close()
    return DemoCatalog(root, url, data, root / "demo", summary.__dict__)


@pytest.fixture(scope="session")
def s3_endpoint() -> Iterator[str]:
    """A local S3 server for the session (``tests/s3_server.py``: ``FTDB_TEST_S3`` or moto in
    server mode on 127.0.0.1)."""
    from tests.s3_server import s3_server

    if not os.environ.get("FTDB_TEST_S3"):
        pytest.importorskip("moto.server", reason="moto[server] starts the local S3 server")
    with s3_server() as endpoint:
        yield endpoint


@pytest.fixture(params=["folder", "s3"])
def store_url(request: pytest.FixtureRequest, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A fresh, empty store URL: a folder, or a bucket of its own on the local S3 server (the
    AWS settings that reach it are put in the environment, for subprocesses too)."""
    if request.param == "folder":
        return (tmp_path / "store-folder").as_posix()
    from tests.s3_server import new_store_url, s3_environment

    pytest.importorskip("s3fs", reason="s3fs reaches object storage")
    for key, value in s3_environment(request.getfixturevalue("s3_endpoint")).items():
        monkeypatch.setenv(key, value)
    return new_store_url()


@pytest.fixture
def store_catalog(
    settings_env: str, store_url: str, monkeypatch: pytest.MonkeyPatch
) -> Iterator[Catalog]:
    """``catalog`` with its store at ``store_url`` (folder or S3; ``FTDB_DATA`` set to it)."""
    monkeypatch.setenv("FTDB_DATA", store_url)
    cat = Catalog(load_settings())
    cat.init()
    yield cat
    cat.close()
    if store_url.startswith("s3://"):
        with contextlib.suppress(Exception):
            cat.store.fs.rm(store_url.split("/")[2], recursive=True)
