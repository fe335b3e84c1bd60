"""Backup and restore of a catalog: the database (SQLite online backup, or ``pg_dump`` of one
snapshot on PostgreSQL), the store manifest (every store file a row points to, with its size
and SHA-256) and, on request, the store files themselves.

A backup folder holds::

    manifest.json      format, ftdb version, revision, backend, row counts, store files
    catalog.sqlite     (SQLite) a copy made with SQLite's online backup API
    catalog.pgdump     (PostgreSQL) pg_dump --format=custom of one exported snapshot
    store/<key>        (--with-store) the store files, verified against their hash

It is written to ``FOLDER.partial-<pid>`` and renamed to FOLDER when complete: a folder that
exists is a whole backup. The row counts and store keys come from the same snapshot as the
database copy. :func:`restore` loads a backup into an empty catalog of the same backend (or,
with ``force``, replaces a catalog's content: an admin's action), copies and verifies the
store files, and checks that every table holds the row count of the manifest.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import shutil
import sqlite3
import subprocess
from contextlib import closing, contextmanager
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import Connection, Engine, func, inspect, select, table, text
from sqlalchemy.orm import Session

import ftdb
from ftdb.catalog import Catalog, CatalogError, RequestError, session_store_keys
from ftdb.settings import redact, redacted_url

FORMAT = 1
MANIFEST = "manifest.json"
SQLITE_FILE = "catalog.sqlite"
PG_FILE = "catalog.pgdump"
STORE_DIR = "store"
#: Tables a freshly initialised catalog may already hold rows in (`ftdb init` adds its admin).
INIT_TABLES = ("alembic_version", "users", "audit_log")
_CHUNK = 1 << 20


class BackupError(CatalogError):
    """A backup or restore that failed or cannot be done: one line saying why."""


@dataclass
class BackupSummary:
    """What a backup holds or a restore loaded."""

    folder: str
    backend: str
    revision: str | None
    tables: dict[str, int]
    store_files: int
    store_bytes: int
    with_store: bool
    missing: list[str] = field(default_factory=list)  # store files not found (backup) or
    # neither in the backup nor in the target store (restore)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


# -- PostgreSQL tools ------------------------------------------------------------------------
def pg_tool(name: str) -> str:
    """The path of ``pg_dump`` / ``pg_restore``: on PATH, else the newest under
    /usr/lib/postgresql/*/bin; BackupError naming the package when absent."""
    found = shutil.which(name)
    if found:
        return found
    versions = sorted(
        glob.glob(f"/usr/lib/postgresql/*/bin/{name}"),
        key=lambda p: int(Path(p).parts[-3]) if Path(p).parts[-3].isdigit() else 0,
    )
    if versions:
        return versions[-1]
    raise BackupError(
        f"{name} not found: install the PostgreSQL client tools (e.g. postgresql-client, the "
        "server's major version or newer) to back up or restore a PostgreSQL catalog"
    )


def _libpq(engine: Engine) -> tuple[str, dict[str, str]]:
    """A libpq URI of the catalog without its password, and the environment carrying it
    (PGPASSWORD): a command line is visible to every user of the host."""
    url = engine.url
    env = dict(os.environ)
    if url.password:
        env["PGPASSWORD"] = str(url.password)
    dsn = url.set(drivername="postgresql", password=None).render_as_string(hide_password=False)
    return dsn, env


def _run(args: list[str], env: dict[str, str], what: str, secret: str) -> None:
    proc = subprocess.run(args, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        lines = (proc.stderr or proc.stdout or "").strip().splitlines()
        detail = redact(lines[-1] if lines else f"exit code {proc.returncode}", secret)
        raise BackupError(f"{what} failed: {detail}")


# -- counting and hashing -------------------------------------------------------------------
def table_counts(conn: Connection) -> dict[str, int]:
    """Row count of every table but alembic_version, in the connection's snapshot."""
    names = sorted(n for n in inspect(conn).get_table_names() if n != "alembic_version")
    return {n: int(conn.scalar(select(func.count()).select_from(table(n)))) for n in names}


def _revision(conn: Connection) -> str | None:
    if "alembic_version" not in inspect(conn).get_table_names():
        return None
    rows = conn.execute(text("SELECT version_num FROM alembic_version")).scalars().all()
    return rows[0] if len(rows) == 1 else None


def _sha256(fh: Any) -> tuple[str, int]:
    h, n = hashlib.sha256(), 0
    while chunk := fh.read(_CHUNK):
        h.update(chunk)
        n += len(chunk)
    return h.hexdigest(), n


def _content_hash(key: str) -> str | None:
    """The SHA-256 a content-addressed key names (``ab/<sha>.parquet``), else None."""
    stem = Path(key).name.split(".", 1)[0]
    return stem if len(stem) == 64 and all(c in "0123456789abcdef" for c in stem) else None


# -- backup ---------------------------------------------------------------------------------
@contextmanager
def _partial(folder: Path):
    """A fresh FOLDER.partial-<pid> that becomes FOLDER when the body succeeds."""
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise RequestError(f"{folder}: exists and is not an empty folder; name a new folder")
    tmp = folder.with_name(f"{folder.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
        if folder.exists():
            folder.rmdir()
        tmp.rename(folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _sqlite_path(engine: Engine) -> str:
    db = engine.url.database
    if not db or db == ":memory:":
        raise RequestError("an in-memory SQLite catalog cannot be backed up or restored")
    return db


def _copy_sqlite(src: str, dst: str) -> None:
    """SQLite's online backup of ``src`` into ``dst`` (consistent while others write)."""
    with closing(sqlite3.connect(src, timeout=30)) as a, closing(sqlite3.connect(dst)) as b:
        a.backup(b)
        b.execute("PRAGMA journal_mode=DELETE")  # one self-contained file


def _snapshot_sqlite(copy: str) -> tuple[str | None, dict[str, int], set[str]]:
    from sqlalchemy import create_engine

    eng = create_engine(f"sqlite:///{copy}")
    try:
        with eng.connect() as conn:
            keys = _keys(conn)
            return _revision(conn), table_counts(conn), keys
    finally:
        eng.dispose()


def _keys(conn: Connection) -> set[str]:
    if "records" not in inspect(conn).get_table_names():
        return set()
    with Session(bind=conn) as s:
        return session_store_keys(s)


def _dump_postgres(engine: Engine, out: Path) -> tuple[str | None, dict[str, int], set[str]]:
    """pg_dump of a snapshot exported by a REPEATABLE READ transaction that also counts the
    rows and reads the store keys: the dump, the counts and the manifest agree."""
    dump = pg_tool("pg_dump")
    dsn, env = _libpq(engine)
    with engine.connect().execution_options(isolation_level="REPEATABLE READ") as conn:
        snapshot = conn.scalar(text("SELECT pg_export_snapshot()"))
        revision, counts, keys = _revision(conn), table_counts(conn), _keys(conn)
        args = [dump, "--format=custom", "--no-owner", "--no-privileges",
                f"--snapshot={snapshot}", f"--file={out}", f"--dbname={dsn}"]  # fmt: skip
        _run(args, env, "pg_dump", str(engine.url.password or ""))
        conn.rollback()
    return revision, counts, keys


def backup(catalog: Catalog, folder: str | Path, *, with_store: bool = False) -> BackupSummary:
    """Back the catalog up into a new ``folder`` (refused when it exists and is not empty)."""
    folder = Path(folder)
    backend = catalog.engine.dialect.name
    if backend not in ("sqlite", "postgresql"):
        raise RequestError(f"backup supports SQLite and PostgreSQL catalogs, not {backend}")
    with _partial(folder) as tmp:
        if backend == "sqlite":
            _copy_sqlite(_sqlite_path(catalog.engine), str(tmp / SQLITE_FILE))
            revision, counts, keys = _snapshot_sqlite(str(tmp / SQLITE_FILE))
        else:
            revision, counts, keys = _dump_postgres(catalog.engine, tmp / PG_FILE)
        if revision is None:
            raise RequestError(f"{redacted_url(catalog.settings.url)} is empty: nothing to back up")
        files, missing = _store_manifest(
            catalog, sorted(keys), tmp / STORE_DIR if with_store else None
        )
        manifest = {
            "format": FORMAT,
            "ftdb_version": ftdb.__version__,
            "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
            "backend": backend,
            "revision": revision,
            "catalog": redacted_url(catalog.settings.url),
            "store": redacted_url(catalog.settings.data),
            "tables": counts,
            "with_store": with_store,
            "store_files": files,
            "missing": missing,
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    return _summary(folder, manifest)


def _summary(folder: Path, manifest: dict[str, Any]) -> BackupSummary:
    files = manifest["store_files"]
    return BackupSummary(
        folder=str(folder),
        backend=manifest["backend"],
        revision=manifest["revision"],
        tables=dict(manifest["tables"]),
        store_files=len(files),
        store_bytes=sum(int(f["size"]) for f in files.values()),
        with_store=bool(manifest["with_store"]),
        missing=list(manifest.get("missing", [])),
    )


def _store_manifest(
    catalog: Catalog, keys: list[str], into: Path | None
) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """{key: {size, sha256}} of the store files; with ``into`` each is copied there and
    hashed on the way (a file whose bytes do not match its content address is an error)."""
    store = catalog.store
    files: dict[str, dict[str, Any]] = {}
    missing: list[str] = []
    for key in keys:
        full = f"{store.root}/{key}"
        if not store.fs.exists(full):
            missing.append(key)
            continue
        if into is None:
            size = int(store.fs.info(full)["size"])
            files[key] = {"size": size, "sha256": _content_hash(key)}
            continue
        dest = into / key
        dest.parent.mkdir(parents=True, exist_ok=True)
        with store.fs.open(full, "rb") as src, dest.open("wb") as out:
            h, size = hashlib.sha256(), 0
            while chunk := src.read(_CHUNK):
                h.update(chunk)
                out.write(chunk)
                size += len(chunk)
        digest = h.hexdigest()
        named = _content_hash(key)
        if named is not None and named != digest:
            raise BackupError(
                f"store file {key} is damaged (SHA-256 {digest[:12]}..., its name says "
                f"{named[:12]}...): run `ftdb store verify`; backup not written"
            )
        files[key] = {"size": size, "sha256": digest}
    return files, missing


# -- restore --------------------------------------------------------------------------------
def read_manifest(folder: str | Path) -> dict[str, Any]:
    """The manifest of a backup folder, checked (format, backend, database file present)."""
    folder = Path(folder)
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RequestError(f"{folder}: not a backup folder (no {MANIFEST})") from None
    except json.JSONDecodeError as exc:
        raise RequestError(f"{path}: not valid JSON ({exc})") from None
    if manifest.get("format") != FORMAT:
        raise RequestError(f"{path}: backup format {manifest.get('format')!r}, expected {FORMAT}")
    db = folder / (SQLITE_FILE if manifest.get("backend") == "sqlite" else PG_FILE)
    if not db.is_file():
        raise RequestError(f"{folder}: the database copy {db.name} is missing")
    return manifest


def _occupied(engine: Engine) -> dict[str, int]:
    """Tables of the target holding rows, beyond what `ftdb init` writes."""
    with engine.connect() as conn:
        counts = table_counts(conn)
    return {t: n for t, n in counts.items() if n and t not in INIT_TABLES}


def restore(catalog: Catalog, folder: str | Path, *, force: bool = False) -> BackupSummary:
    """Load the backup in ``folder`` into this catalog and its store; see the module doc."""
    from ftdb import migrate

    folder = Path(folder)
    manifest = read_manifest(folder)
    backend = catalog.engine.dialect.name
    if manifest["backend"] != backend:
        raise RequestError(
            f"{folder} is a {manifest['backend']} backup; this catalog is {backend}: restore "
            f"it into a {manifest['backend']} catalog (FTDB_URL)"
        )
    occupied = _occupied(catalog.engine)
    if occupied and not force:
        some = ", ".join(f"{t} ({n:,} rows)" for t, n in list(occupied.items())[:4])
        raise RequestError(
            f"{redacted_url(catalog.settings.url)} is not empty ({some}); restore into an empty "
            "catalog, or add --force to replace its content"
        )
    if occupied:
        from ftdb.permissions import check

        check(catalog, "migrate")  # replacing a catalog's content: an admin's action
    files, missing = _restore_store(catalog, folder, manifest)
    with migrate.migration_lock(catalog.engine):
        if backend == "sqlite":
            catalog.engine.dispose()
            _copy_sqlite(str(folder / SQLITE_FILE), _sqlite_path(catalog.engine))
            with closing(sqlite3.connect(_sqlite_path(catalog.engine))) as conn:
                conn.execute("PRAGMA journal_mode=WAL")
        else:
            _restore_postgres(catalog.engine, folder / PG_FILE)
    with catalog.engine.connect() as conn:
        counts, revision = table_counts(conn), _revision(conn)
    differ = {t: (n, counts.get(t)) for t, n in manifest["tables"].items() if counts.get(t) != n}
    if differ or revision != manifest["revision"]:
        raise BackupError(
            f"restore of {folder} does not match its manifest (revision {revision} vs "
            f"{manifest['revision']}; tables {differ})"
        )
    return BackupSummary(
        folder=str(folder),
        backend=backend,
        revision=revision,
        tables=counts,
        store_files=files,
        store_bytes=sum(int(f["size"]) for f in manifest["store_files"].values()),
        with_store=bool(manifest["with_store"]),
        missing=missing,
    )


def _restore_postgres(engine: Engine, dump: Path) -> None:
    """Empty the public schema, then pg_restore the dump in one transaction."""
    restore_tool = pg_tool("pg_restore")
    engine.dispose()
    with engine.begin() as conn:
        names = inspect(conn).get_table_names()
        if names:
            quoted = ", ".join('"' + n.replace('"', '""') + '"' for n in names)
            conn.execute(text(f"DROP TABLE IF EXISTS {quoted} CASCADE"))
    engine.dispose()
    dsn, env = _libpq(engine)
    args = [restore_tool, "--no-owner", "--no-privileges", "--single-transaction",
            "--exit-on-error", f"--dbname={dsn}", str(dump)]  # fmt: skip
    _run(args, env, "pg_restore", str(engine.url.password or ""))


def _restore_store(
    catalog: Catalog, folder: Path, manifest: dict[str, Any]
) -> tuple[int, list[str]]:
    """Copy the backup's store files into the catalog's store (files there already with the
    right hash are kept), every file verified by its SHA-256; refused before any copy when a
    file is neither in the backup nor in the store. Returns (files, keys the backup itself
    lacked: missing when it was made)."""
    store = catalog.store
    to_copy: list[tuple[str, Path, str | None]] = []
    absent: list[str] = []
    for key, info in manifest["store_files"].items():
        want = info.get("sha256")
        full = f"{store.root}/{key}"
        if store.fs.exists(full):
            with store.fs.open(full, "rb") as fh:
                if want is None or _sha256(fh)[0] == want:
                    continue
        src = folder / STORE_DIR / key
        if not src.is_file():
            absent.append(key)
        to_copy.append((key, src, want))
    if absent:
        raise BackupError(
            f"{len(absent)} store file(s) the backup's rows need are neither in {folder} nor "
            f"intact in the store {redacted_url(catalog.settings.data)} (first: {absent[0]}); "
            "point FTDB_DATA at the store, or restore a backup made with --with-store"
        )
    for key, src, want in to_copy:
        with src.open("rb") as fh:
            digest, _ = _sha256(fh)
        if want is not None and digest != want:
            raise BackupError(f"{src}: damaged (its SHA-256 does not match the manifest)")
        full = f"{store.root}/{key}"
        part = f"{full}.restore-{os.getpid()}"
        store.fs.makedirs(full.rsplit("/", 1)[0], exist_ok=True)
        store.fs.put_file(str(src), part)
        store.fs.mv(part, full)  # whole files only under a content address
    return len(manifest["store_files"]), list(manifest.get("missing", []))
