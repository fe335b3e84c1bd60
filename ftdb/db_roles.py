"""Who may migrate a catalog, and the PostgreSQL roles and GRANTs behind the ftdb roles.

On PostgreSQL every ftdb user is a database role (LOGIN) of the same name with the GRANTs of
their ftdb role, so the database refuses what the role does not allow even to raw SQL:

- ``viewer``: SELECT on every table but ``user_passwords``;
- ``engineer``, ``reviewer``: also INSERT, UPDATE, DELETE on the catalog tables, INSERT only
  on ``reviews`` and ``audit_log`` (append-only), nothing more on ``users`` (the core allows
  only reviewers to accept a run);
- ``admin``: every privilege on every table and sequence (WITH GRANT OPTION), CREATEROLE.

A disabled user keeps a viewer's GRANTs and loses LOGIN. The GRANTs are applied again to
every user after each upgrade (new tables).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sqlalchemy import Connection, inspect, select, text
from sqlalchemy.exc import SQLAlchemyError

from ftdb.catalog import PermissionDenied
from ftdb.permissions import identity, is_postgres, os_login, quote_ident

if TYPE_CHECKING:
    from ftdb.catalog import Catalog

#: Tables nobody but admins reads (on PostgreSQL).
SECRET_TABLES = ("user_passwords",)
#: Tables writers may only append to.
APPEND_ONLY = ("reviews", "audit_log")
#: Tables only admins change.
ADMIN_TABLES = ("users", "user_passwords", "alembic_version")


def check_can_migrate(catalog: Catalog) -> None:
    """PermissionDenied unless who runs the migration may: an admin, or anyone when the
    catalog has no admin yet (new, or from before roles). Read with plain SQL: the schema
    may be older than the models."""
    rows = _user_rows(catalog)
    if rows is None:
        return  # no users table: a new catalog
    admins = {name for name, role, _ in rows if role == "admin"}
    if not admins:
        return
    if is_postgres(catalog):
        name = identity(catalog)
        ok = name in admins
    else:  # the name, or a new alias of an admin's OS login (ftdb.permissions)
        name, me = catalog.settings.user or os_login(), os_login()
        new = name not in {n for n, _, _ in rows}
        ok = name in admins or (new and any(r == "admin" and me in (n, lg) for n, r, lg in rows))
    if not ok:
        role = {n: r for n, r, _ in rows}.get(name, "not a user")
        raise PermissionDenied(
            f"{name} ({role}) may not migrate the catalog: needs role admin "
            f"(admins: {', '.join(sorted(admins))})"
        )


def _user_rows(catalog: Catalog) -> list[tuple[str, str, str | None]] | None:
    """(name, role, login) of every user, read with plain SQL (login None before 0004);
    None without a users table."""
    for sql in ("SELECT name, role, login FROM users", "SELECT name, role, NULL FROM users"):
        try:
            with catalog.engine.connect() as conn:
                return [(str(n), str(r), lg) for n, r, lg in conn.execute(text(sql))]
        except SQLAlchemyError:
            continue
    return None


def after_upgrade(catalog: Catalog) -> None:
    """At head: make sure the catalog has an admin (the one who ran the upgrade, when none)
    and, on PostgreSQL, that every user's GRANTs cover the tables now there."""
    from ftdb.models import User
    from ftdb.permissions import _resolving, _write_user, acting_user

    with catalog.session() as s:
        has_admin = s.scalar(select(User.id).where(User.role == "admin").limit(1))
        if has_admin is None:
            new = s.scalar(select(User.id).limit(1)) is None  # a new catalog: its creator
            with _resolving(s):
                me = acting_user(catalog, s)
                old, me.role = me.role, "admin"
                _write_user(s, me)
            if not new:  # an existing catalog's first admin: who and when, in the log
                catalog.audit(s, "user", me.id, "set_role", {"role": [old, "admin"]})
    if is_postgres(catalog):
        with catalog.engine.begin() as conn:
            names = conn.execute(text("SELECT name, role, disabled FROM users")).all()
            for name, role, disabled in names:
                if role_exists(conn, name):
                    grant(conn, name, "viewer" if disabled else role)


def role_exists(conn: Connection, name: str) -> bool:
    q = text("SELECT 1 FROM pg_roles WHERE rolname = :n")
    return conn.execute(q, {"n": name}).first() is not None


def _is_superuser(conn: Connection, name: str) -> bool:
    q = text("SELECT rolsuper FROM pg_roles WHERE rolname = :n")
    return bool(conn.execute(q, {"n": name}).scalar())


def create_role(conn: Connection, name: str) -> bool:
    """CREATE ROLE name LOGIN unless it exists (a DBA may have made it, e.g. with a
    password); the admin running this gets membership, so the dashboard can act for the
    user (SET ROLE). Returns True when created."""
    created = not role_exists(conn, name)
    if created:
        conn.execute(text(f"CREATE ROLE {quote_ident(name)} LOGIN"))
    else:
        conn.execute(text(f"ALTER ROLE {quote_ident(name)} LOGIN"))
    me = str(conn.execute(text("SELECT current_user")).scalar_one())
    if me != name and not _is_superuser(conn, me):
        conn.execute(text(f"GRANT {quote_ident(name)} TO {quote_ident(me)}"))
    return created


def grant(conn: Connection, name: str, role: str) -> None:
    """Replace the role's privileges on this database's tables with those of ``role``."""
    who = quote_ident(name)
    db = quote_ident(str(conn.execute(text("SELECT current_database()")).scalar_one()))
    tables = inspect(conn).get_table_names(schema="public")
    conn.execute(text(f"REVOKE ALL ON ALL TABLES IN SCHEMA public FROM {who}"))
    conn.execute(text(f"REVOKE ALL ON ALL SEQUENCES IN SCHEMA public FROM {who}"))
    conn.execute(text(f"GRANT CONNECT ON DATABASE {db} TO {who}"))
    conn.execute(text(f"GRANT USAGE ON SCHEMA public TO {who}"))
    if role == "admin":
        conn.execute(text(f"GRANT ALL ON ALL TABLES IN SCHEMA public TO {who} WITH GRANT OPTION"))
        conn.execute(
            text(f"GRANT ALL ON ALL SEQUENCES IN SCHEMA public TO {who} WITH GRANT OPTION")
        )
        conn.execute(text(f"ALTER ROLE {who} CREATEROLE"))
        return
    if not _is_superuser(conn, name):
        conn.execute(text(f"ALTER ROLE {who} NOCREATEROLE"))
    readable = [t for t in tables if t not in SECRET_TABLES]
    if readable:
        conn.execute(text(f"GRANT SELECT ON {_list(readable)} TO {who}"))
    if role == "viewer":
        return
    writable = [t for t in readable if t not in (*APPEND_ONLY, *ADMIN_TABLES)]
    if writable:
        conn.execute(text(f"GRANT INSERT, UPDATE, DELETE ON {_list(writable)} TO {who}"))
    appendable = [t for t in APPEND_ONLY if t in tables]
    if appendable:
        conn.execute(text(f"GRANT INSERT ON {_list(appendable)} TO {who}"))
    conn.execute(text(f"GRANT USAGE, SELECT ON ALL SEQUENCES IN SCHEMA public TO {who}"))


def disable_role(conn: Connection, name: str) -> None:
    """A disabled user: viewer GRANTs, no LOGIN."""
    grant(conn, name, "viewer")
    conn.execute(text(f"ALTER ROLE {quote_ident(name)} NOLOGIN"))


def _list(tables: list[str]) -> str:
    return ", ".join(f"public.{quote_ident(t)}" for t in tables)
