"""The catalog's Python API: one object holding the engine, sessions and the store.

Example::

    from ftdb.catalog import Catalog
    cat = Catalog.open()            # settings from env / ftdb.toml / defaults
    cat.init()                      # alembic upgrade head
    with cat.session() as s: ...    # a transaction; commits on success, rolls back on error
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlalchemy import Engine, func, select
from sqlalchemy.orm import Session, selectinload

from ftdb.db import make_engine, make_sessionmaker
from ftdb.models import (
    Aircraft,
    AuditEntry,
    Channel,
    Configuration,
    Flight,
    Maneuver,
    Record,
    RecordFile,
    User,
)
from ftdb.settings import Settings, load_settings, redacted_url

if TYPE_CHECKING:
    from ftdb.leases import StoreLeaseHolder
    from ftdb.store import TimeHistoryStore  # numpy, pyarrow, fsspec: when the store is used

_VERSIONS_DIR = Path(__file__).resolve().parent.parent / "migrations" / "versions"


def _plain_heads() -> tuple[str, ...] | None:
    """The single head revision of the migration scripts, read with ``ast`` (no Alembic);
    None when a script does not state ``revision`` and ``down_revision`` as plain strings
    (or None), or when there is not exactly one head."""
    import ast

    revs: set[str] = set()
    downs: set[str] = set()
    for path in sorted(_VERSIONS_DIR.glob("*.py")):
        text = path.read_text(encoding="utf-8")
        top = text.split("\ndef ", 1)[0]  # the assignments come before the functions
        try:
            tree = ast.parse(top)
        except SyntaxError:
            return None
        found: dict[str, object] = {}
        for node in tree.body:
            target = node.target if isinstance(node, ast.AnnAssign) else None
            if isinstance(node, ast.Assign) and len(node.targets) == 1:
                target = node.targets[0]
            if isinstance(target, ast.Name) and target.id in ("revision", "down_revision"):
                value = node.value  # type: ignore[union-attr]
                if not isinstance(value, ast.Constant):
                    return None  # tuples (merges) and expressions: left to Alembic
                found[target.id] = value.value
        rev, down = found.get("revision", ...), found.get("down_revision", ...)
        if not isinstance(rev, str) or not (down is None or isinstance(down, str)):
            return None
        revs.add(rev)
        if down is not None:
            downs.add(down)
    heads = revs - downs
    return (heads.pop(),) if len(heads) == 1 and downs <= revs else None


def _plain_revision(engine: Engine) -> str | None:
    """The one row of ``alembic_version`` (None: no table, no row or several rows)."""
    from sqlalchemy import text
    from sqlalchemy.exc import SQLAlchemyError

    try:
        with engine.connect() as conn:
            rows = conn.execute(text("SELECT version_num FROM alembic_version")).all()
    except SQLAlchemyError:
        return None
    return str(rows[0][0]) if len(rows) == 1 else None


class CatalogError(Exception):
    """A catalog request that cannot be served (unknown name, bad definition, old schema)."""


class RequestError(CatalogError):
    """A request or definition that cannot be right (unknown value or name, inverted range,
    wrong type): refused before any work; the CLI shows it as a usage error (exit code 2)."""


class PermissionDenied(CatalogError):
    """The user's role does not allow the change (ftdb.vocab.ROLES)."""


class DatabaseLocked(CatalogError):
    """SQLite stayed locked by another writer past its busy timeout (ftdb.races)."""


# Roles that may change or delete catalog rows (a viewer only reads; ftdb.permissions).
EDITOR_ROLES = ("engineer", "reviewer", "admin")


CONFIG_FIELDS = (
    "flaps_deg",
    "slats",
    "gear",
    "speed_brake",
    "stores",
    "control_law",
    "mass",
    "cg_mac",
    "ix",
    "iy",
    "iz",
    "ixz",
)


def superseded_records() -> Any:
    """SELECT of the ids of records a newer version (same SHA-256, higher version: `ingest
    --force`) supersedes; queries, coverage and listings leave them out unless asked. Built
    once (Core tables), so that the statements using it keep their compiled-cache entry."""
    global _SUPERSEDED
    if _SUPERSEDED is None:
        from sqlalchemy import exists

        r = Record.__table__
        newer = r.alias("newer_version")
        forced = r.alias("forced")  # hashes with a version 2 or more: few, looked up once
        _SUPERSEDED = select(r.c.id).where(
            r.c.sha256.in_(select(forced.c.sha256).where(forced.c.version > 1)),
            exists().where(newer.c.sha256 == r.c.sha256, newer.c.version > r.c.version),
        )
    return _SUPERSEDED


_SUPERSEDED: Any = None


class Catalog:
    """The catalog database plus the time-history store it points into."""

    def __init__(self, settings: Settings, engine: Engine | None = None) -> None:
        self.settings = settings
        self.engine = engine or make_engine(settings.url)
        self._sessions = make_sessionmaker(self.engine)
        self._store: TimeHistoryStore | None = None
        from ftdb import permissions
        from ftdb.races import advise_on_lock

        advise_on_lock(self.engine)  # SQLite's "database is locked": one line with advice

        permissions.install(self._sessions)  # every write checks the acting user's role

    @classmethod
    def open(cls, *, url: str | None = None, data: str | None = None) -> Catalog:
        """Open the catalog named by the settings (arguments override them)."""
        return cls(load_settings(url=url, data=data))

    @property
    def store(self) -> TimeHistoryStore:
        if self._store is None:
            from ftdb.store import TimeHistoryStore

            self._store = TimeHistoryStore(self.settings.data)
        return self._store

    def store_lease(self, purpose: str) -> StoreLeaseHolder:
        """A lease announcing that this process writes store files until the catalog rows that
        point to them are committed (``with catalog.store_lease("..."):``; ``ftdb.leases``)."""
        from ftdb.leases import StoreLeaseHolder

        return StoreLeaseHolder(self.engine, purpose, holder=self.settings.user)

    @property
    def user(self) -> str:
        """The name writes are recorded under (ftdb.permissions.identity)."""
        from ftdb.permissions import identity

        return identity(self)

    # -- schema -------------------------------------------------------------------------
    def init(self, revision: str = "head") -> None:
        """Create or upgrade the schema (default: to head) and make sure the store folder
        exists. Upgrading a catalog that has an admin needs an admin; the one who creates a
        catalog (or first upgrades one without an admin) becomes its admin."""
        from ftdb import migrate  # Alembic loads only when the schema is touched
        from ftdb.db_roles import after_upgrade, check_can_migrate

        with migrate.migration_lock(self.engine):  # two inits at once take turns, wholly
            check_can_migrate(self)
            migrate.upgrade(self.engine, revision)
            if migrate.is_current(self.engine):
                after_upgrade(self)
        _ = self.store

    def require_current(self) -> None:
        """Raise a clear error when the schema is missing or behind the code.

        Fast path without Alembic (about 0.1 s of imports, on every ingest): the database's
        ``alembic_version`` row equals the one head read from the migration scripts'
        ``revision``/``down_revision`` lines. Anything else (no or several rows, several
        heads, a script not read plainly) is decided by Alembic.
        """
        if _plain_revision(self.engine) in (_plain_heads() or ()):
            return
        from ftdb import migrate

        if not migrate.is_current(self.engine):
            rev = migrate.current(self.engine)
            state = "empty" if rev is None else f"at revision {rev}"
            raise CatalogError(
                f"catalog {redacted_url(self.settings.url)} is {state}; run `ftdb init` or "
                "`ftdb db upgrade`"
            )

    # -- sessions -----------------------------------------------------------------------
    @contextmanager
    def session(self) -> Iterator[Session]:
        """A session in one transaction: commit on success, roll back on any error."""
        with self._sessions() as s, s.begin():
            s.info["ftdb_catalog"] = self  # writes are checked (ftdb.permissions.install)
            yield s

    def close(self) -> None:
        self.engine.dispose()

    # -- users and audit ----------------------------------------------------------------
    def get_user(self, s: Session, name: str | None = None, role: str = "engineer") -> User:
        """The acting user (``name`` None; ftdb.permissions.acting_user), or the user of that
        name, created with ``role`` on first use (creating users needs an admin)."""
        from ftdb.permissions import acting_user

        if name is None:
            return acting_user(self, s)
        from ftdb.races import insert_missing  # two first commands of a new user at once

        return insert_missing(s, User, {"name": name, "role": role}, ("name",))[0]

    def require(self, s: Session, action: str, user: str | None = None) -> User:
        """The acting user, whose role must allow ``action`` (ftdb.permissions.ACTIONS)."""
        from ftdb.permissions import require

        return require(self, s, action, user=user)

    def require_editor(self, s: Session, user: str | None = None) -> User:
        """The acting user, who must have a role that may change catalog rows (not a viewer);
        ``user``: act for that user (an admin only, ftdb.permissions)."""
        return self.require(s, "edit", user)

    def audit(
        self,
        s: Session,
        entity: str,
        entity_id: int,
        action: str,
        changes: dict[str, Any],
        user: str | None = None,
    ) -> AuditEntry:
        """Append one entry to the audit log in the caller's transaction: the acting user
        (``user``: acting for them, ftdb.permissions) and the real login."""
        from ftdb.permissions import acting_user, login

        u = acting_user(self, s, user)
        entry = AuditEntry(
            user_id=u.id,
            user_name=u.name,
            login=login(self),
            entity=entity,
            entity_id=entity_id,
            action=action,
            changes=changes,
        )
        s.add(entry)
        return entry

    def audit_entries(
        self,
        entities: tuple[str, ...] | None = None,
        entity_id: int | None = None,
        *,
        limit: int = 100,
    ) -> list[dict[str, Any]]:
        """The newest audit-log entries (of those entities, of that id): who, when, what."""
        with self.session() as s:
            q = select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)
            if entities:
                q = q.where(AuditEntry.entity.in_(entities))
            if entity_id is not None:
                q = q.where(AuditEntry.entity_id == entity_id)
            return [
                {"id": e.id, "at": e.at, "user": e.user_name, "login": e.login,
                 "entity": e.entity, "entity_id": e.entity_id, "action": e.action,
                 "changes": e.changes}
                for e in s.scalars(q)
            ]  # fmt: skip

    # -- aircraft -----------------------------------------------------------------------
    def add_aircraft(self, definition: dict[str, Any], *, replace: bool = False) -> int:
        """Add an aircraft from its definition (docs/aircraft.md); returns its id. Unknown
        keys and wrong types are refused (``ftdb.guards.check_aircraft_definition``)."""
        from ftdb.guards import check_aircraft_definition

        definition = check_aircraft_definition(definition)
        name = definition["name"]
        geom = definition["geometry"]
        with self.session() as s:
            self.require(s, "edit")
            from ftdb.races import insert_missing  # two `aircraft add` at once: one adds it

            ref = {f"{k}_ref": float(geom[g]) for k, g in (("s", "s"), ("b", "b"), ("c", "cbar"))}
            ac, created = insert_missing(s, Aircraft, {"name": name, **ref}, ("name",))
            if not created and not replace:
                raise RequestError(f"aircraft {name!r} exists (use --replace to update it)")
            ac.type = definition.get("type", "")
            ac.registration = definition.get("registration", "")
            ac.hq_class = str(definition.get("hq_class", "I"))
            ac.s_ref, ac.b_ref, ac.c_ref = (float(geom[k]) for k in ("s", "b", "cbar"))
            ac.sign_convention = dict(definition.get("sign_convention", {}))
            ac.thrust = dict(definition.get("thrust", {}))
            ac.predicted = dict(definition.get("predicted", {}))
            ac.definition = definition
            s.flush()
            existing = {c.name: c for c in ac.configurations}
            for cfg in definition.get("configurations", []):
                row = existing.get(cfg["name"]) or Configuration(name=cfg["name"])
                for key in CONFIG_FIELDS:
                    if key in cfg:
                        setattr(row, key, cfg[key])
                row.extra = {k: v for k, v in cfg.items() if k not in (*CONFIG_FIELDS, "name")}
                if row.id is None:
                    ac.configurations.append(row)
            s.flush()
            return ac.id

    def add_aircraft_file(self, path: str | Path, *, replace: bool = False) -> int:
        """Add an aircraft from a TOML definition file."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                definition = tomllib.load(fh)
        except FileNotFoundError as exc:
            raise RequestError(f"{path}: no such file") from exc
        except tomllib.TOMLDecodeError as exc:
            raise RequestError(f"{path}: not valid TOML: {exc}") from exc
        try:
            return self.add_aircraft(definition, replace=replace)
        except CatalogError as exc:
            raise type(exc)(f"{path}: {exc}") from exc

    def aircraft(self, s: Session, name_or_id: str | int) -> Aircraft:
        """Look up an aircraft by name or id."""
        q = select(Aircraft).options(selectinload(Aircraft.configurations))
        if isinstance(name_or_id, int) or str(name_or_id).isdigit():
            ac = s.scalar(q.where(Aircraft.id == int(name_or_id)))
        else:
            ac = s.scalar(q.where(Aircraft.name == str(name_or_id)))
        if ac is None:
            names = s.scalars(select(Aircraft.name).order_by(Aircraft.name)).all()
            from ftdb.guards import unknown

            raise RequestError(unknown("aircraft", str(name_or_id), names))
        return ac

    def list_aircraft(self) -> list[dict[str, Any]]:
        with self.session() as s:
            n_flights = dict(
                s.execute(select(Flight.aircraft_id, func.count()).group_by(Flight.aircraft_id))
                .tuples()
                .all()
            )
            rows = s.scalars(
                select(Aircraft)
                .options(selectinload(Aircraft.configurations))
                .order_by(Aircraft.id)
            ).all()
            return [
                {
                    "id": a.id,
                    "name": a.name,
                    "type": a.type,
                    "registration": a.registration,
                    "s_ref_m2": a.s_ref,
                    "b_ref_m": a.b_ref,
                    "c_ref_m": a.c_ref,
                    "configurations": [c.name for c in a.configurations],
                    "flights": n_flights.get(a.id, 0),
                }
                for a in rows
            ]

    def find_configuration(
        self, s: Session, aircraft_id: int, name: str | None = None, **attrs: Any
    ) -> Configuration | None:
        """The aircraft's configuration of that name, or the first one matching the attributes."""
        q = select(Configuration).where(Configuration.aircraft_id == aircraft_id)
        if name is not None:
            q = q.where(Configuration.name == name)
        for key, val in attrs.items():
            q = q.where(getattr(Configuration, key) == val)
        return s.scalars(q.order_by(Configuration.id)).first()

    # -- flights and records ------------------------------------------------------------
    def get_or_create_flight(
        self, s: Session, aircraft: Aircraft, sortie: str, **fields: Any
    ) -> Flight:
        """The flight of that aircraft and sortie, created (with the fields) when new."""
        from ftdb.races import insert_missing  # another ingest may create it at the same time

        values = {"aircraft_id": aircraft.id, "sortie": sortie, **fields}
        return insert_missing(s, Flight, values, ("aircraft_id", "sortie"))[0]

    def list_flights(
        self, aircraft: str | None = None, *, all_versions: bool = False
    ) -> list[dict[str, Any]]:
        """Flights with their record and maneuver counts (superseded record versions left
        out of the counts unless ``all_versions``)."""
        with self.session() as s:
            current = Record.id.not_in(superseded_records()) if not all_versions else None
            join_on = Record.flight_id == Flight.id
            q = (
                select(Flight, Aircraft.name, func.count(Record.id.distinct()))
                .join(Aircraft, Aircraft.id == Flight.aircraft_id)
                .outerjoin(Record, join_on if current is None else join_on & current)
                .group_by(Flight.id, Aircraft.name)
                .order_by(Flight.id)
            )
            if aircraft:
                q = q.where(Aircraft.name == self.aircraft(s, aircraft).name)
            n_q = select(Maneuver.flight_id, func.count()).group_by(Maneuver.flight_id)
            if not all_versions:
                n_q = n_q.where(Maneuver.record_id.not_in(superseded_records()))
            n_man = dict(s.execute(n_q).tuples().all())
            return [
                {
                    "id": f.id,
                    "aircraft": name,
                    "sortie": f.sortie,
                    "date": f.date.isoformat() if f.date else None,
                    "crew": f.crew,
                    "records": n_rec,
                    "maneuvers": n_man.get(f.id, 0),
                    "notes": f.notes,
                }
                for f, name, n_rec in s.execute(q).tuples()
            ]

    def list_records(
        self, flight_id: int | None = None, *, all_versions: bool = False
    ) -> list[dict[str, Any]]:
        """Records (of one flight); superseded versions only with ``all_versions``."""
        with self.session() as s:
            q = select(Record).options(selectinload(Record.channels)).order_by(Record.id)
            if flight_id is not None:
                if s.get(Flight, flight_id) is None:
                    raise RequestError(f"no flight {flight_id} (see `ftdb flights list`)")
                q = q.where(Record.flight_id == flight_id)
            old = set(s.scalars(superseded_records()))
            rows = [self._record_row(r) | {"superseded": r.id in old} for r in s.scalars(q)]
            return rows if all_versions else [r for r in rows if not r["superseded"]]

    @staticmethod
    def _record_row(r: Record) -> dict[str, Any]:
        return {
            "id": r.id,
            "flight_id": r.flight_id,
            "source_name": r.source_name,
            "format": r.format,
            "size_bytes": r.size_bytes,
            "sha256": r.sha256,
            "version": r.version,
            "duration_s": r.duration,
            "channels": len(r.channels),
            "reader": f"{r.reader} {r.reader_version}".strip(),
            "profile": r.profile_name,
            "ingested_at": r.ingested_at.isoformat() if r.ingested_at else None,
        }

    def record_detail(self, record_id: int) -> dict[str, Any]:
        """A record with its store files and channels."""
        with self.session() as s:
            r = s.scalar(
                select(Record)
                .options(selectinload(Record.channels), selectinload(Record.files))
                .where(Record.id == record_id)
            )
            if r is None:
                raise RequestError(f"no record {record_id}")
            out = self._record_row(r)
            out["superseded"] = r.id in set(s.scalars(superseded_records()))
            out["files"] = [
                {
                    "id": f.id,
                    "group": f.group,
                    "sample_rate_hz": f.sample_rate,
                    "n_samples": f.n_samples,
                    "path": f.path,
                    "size_bytes": f.size_bytes,
                }
                for f in r.files
            ]
            out["channel_list"] = [
                {
                    "name": c.name,
                    "source_name": c.source_name,
                    "unit": c.unit,
                    "source_unit": c.source_unit,
                    "sample_rate_hz": c.sample_rate,
                    "derived": c.derived,
                    "min": c.minimum,
                    "max": c.maximum,
                    "mean": c.mean,
                    "n_nan": c.n_nan,
                }
                for c in r.channels
            ]
            out["metadata"] = r.meta
            return out

    # -- time histories -----------------------------------------------------------------
    def read_channels(
        self,
        record_id: int,
        channels: list[str] | None = None,
        t0: float | None = None,
        t1: float | None = None,
    ) -> dict[str, Any]:
        """Samples of a record's channels over [t0, t1] s, per rate group.

        Returns ``{group: DataFrame indexed by time [s]}``; only groups holding one of the
        requested channels are read.
        """
        with self.session() as s:
            files = s.scalars(
                select(RecordFile).where(RecordFile.record_id == record_id).order_by(RecordFile.id)
            ).all()
            if not files:
                raise CatalogError(f"no record {record_id} (or it has no time histories)")
            by_file: dict[int, list[str]] = {}
            q = select(Channel.file_id, Channel.name).where(Channel.record_id == record_id)
            for fid, name in s.execute(q).tuples():
                if channels is None or name in channels:
                    by_file.setdefault(fid, []).append(name)
            if channels is not None:
                found = {n for names in by_file.values() for n in names}
                absent = [c for c in channels if c not in found]
                if absent:
                    raise CatalogError(f"record {record_id} has no channel {', '.join(absent)}")
            return {
                f.group: self.store.read_frame(f.path, by_file[f.id], t0, t1)
                for f in files
                if f.id in by_file
            }

    def referenced_store_keys(self) -> set[str]:
        """Every store key a catalog row points to (check results: ``figures['store_path']``)."""
        with self.session() as s:
            return session_store_keys(s)

    def gc_store(self, *, dry_run: bool = False, grace_s: float = 0.0) -> list[str]:
        """Remove store files that no catalog row references, except files younger than
        ``grace_s`` and those of running ingests (their leases, ``ftdb.store_gc``)."""
        from ftdb.store_gc import collect_garbage

        return collect_garbage(self, grace_s=grace_s, dry_run=dry_run).removed


def session_store_keys(s: Session) -> set[str]:
    """Every store key a catalog row points to, read in the session ``s`` (its snapshot)."""
    from ftdb.models import AnalysisRun, CheckResult, DragPolar

    keys = set(s.scalars(select(RecordFile.path)))
    keys |= {k for k in s.scalars(select(AnalysisRun.store_path)) if k}
    keys |= {k for k in s.scalars(select(DragPolar.points_path)) if k}
    path = CheckResult.figures["store_path"].as_string()
    keys |= {k for k in s.scalars(select(path).where(path.is_not(None))) if k}
    return keys
