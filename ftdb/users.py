"""User administration (admins only, audited) and dashboard passwords (argon2 hashes).

On PostgreSQL adding a user also creates their database role and GRANTs (ftdb.db_roles);
on SQLite a user is a row (``login``: the OS login that may act under the name).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select

from ftdb.catalog import Catalog, RequestError
from ftdb.models import User
from ftdb.models.people import UserPassword
from ftdb.permissions import is_postgres, require
from ftdb.vocab import ROLES

#: Shortest dashboard password accepted [characters].
MIN_PASSWORD = 8
_NAME_MAX = 100


def _check_role(role: str) -> str:
    if role not in ROLES:
        raise RequestError(f"role must be one of {', '.join(ROLES)}, not {role!r}")
    return role


def _check_name(name: str) -> str:
    name = name.strip()
    if not name or len(name) > _NAME_MAX or any(c in name for c in '"\n\r\t\0'):
        raise RequestError(
            f"user name {name!r}: 1-{_NAME_MAX} characters, no quotes, tabs or line breaks"
        )
    return name


def _get(s: Any, name: str) -> User:
    u = s.scalar(select(User).where(User.name == name))
    if u is None:
        names = s.scalars(select(User.name).order_by(User.name)).all()
        from ftdb.guards import unknown

        raise RequestError(unknown("user", name, names))
    return u


#: The argon2 hasher (None: argon2-cffi's defaults, RFC 9106's low-memory profile). Hashes
#: carry their parameters, so a hash made with other ones still verifies.
PASSWORD_HASHER: Any = None


def _hasher() -> Any:
    global PASSWORD_HASHER
    if PASSWORD_HASHER is None:
        from argon2 import PasswordHasher

        PASSWORD_HASHER = PasswordHasher()
    return PASSWORD_HASHER


def _hash(password: str) -> str:
    if len(password) < MIN_PASSWORD:
        raise RequestError(f"a password needs at least {MIN_PASSWORD} characters")
    return str(_hasher().hash(password))


def add_user(
    catalog: Catalog,
    name: str,
    role: str,
    *,
    login: str | None = None,
    password: str | None = None,
) -> dict[str, Any]:
    """Add a user (on PostgreSQL: their LOGIN role and GRANTs); admins only, audited."""
    name, role = _check_name(name), _check_role(role)
    if is_postgres(catalog) and login not in (None, name):
        raise RequestError("on PostgreSQL a user's login is the user name itself (no --login)")
    with catalog.session() as s:
        require(catalog, s, "users")
        if s.scalar(select(User.id).where(User.name == name)) is not None:
            raise RequestError(f"user {name!r} exists (use `ftdb users set-role`)")
        u = User(name=name, role=role, login=name if is_postgres(catalog) else login)
        s.add(u)
        s.flush()
        if password is not None:
            s.add(UserPassword(user_id=u.id, hash=_hash(password)))
        changes: dict[str, Any] = {"name": name, "role": role, "login": u.login}
        if is_postgres(catalog):
            from ftdb import db_roles

            conn = s.connection()
            changes["database_role_created"] = db_roles.create_role(conn, name)
            db_roles.grant(conn, name, role)
        catalog.audit(s, "user", u.id, "create", changes | {"password": password is not None})
        return _row(u, password is not None)


def set_role(catalog: Catalog, name: str, role: str) -> dict[str, Any]:
    """Change a user's role (and their GRANTs on PostgreSQL); admins only, audited."""
    role = _check_role(role)
    with catalog.session() as s:
        me = require(catalog, s, "users")
        u = _get(s, name)
        if u.id == me.id and role != "admin":
            _keep_an_admin(s, u)
        old, u.role = u.role, role
        s.flush()
        if is_postgres(catalog):
            from ftdb import db_roles

            conn = s.connection()
            if db_roles.role_exists(conn, name):
                db_roles.grant(conn, name, "viewer" if u.disabled else role)
        catalog.audit(s, "user", u.id, "set_role", {"role": [old, role]})
        return _row(u, _has_password(s, u))


def set_disabled(catalog: Catalog, name: str, disabled: bool = True) -> dict[str, Any]:
    """Disable a user (they keep their history; on PostgreSQL no LOGIN, read-only), or
    enable them again; admins only, audited."""
    with catalog.session() as s:
        me = require(catalog, s, "users")
        u = _get(s, name)
        if disabled and u.role == "admin":
            _keep_an_admin(s, u)
        if disabled and u.id == me.id:
            raise RequestError("you cannot disable yourself (another admin can)")
        u.disabled = disabled
        s.flush()
        if is_postgres(catalog):
            from ftdb import db_roles

            conn = s.connection()
            if db_roles.role_exists(conn, name):
                if disabled:
                    db_roles.disable_role(conn, name)
                else:
                    db_roles.create_role(conn, name)
                    db_roles.grant(conn, name, u.role)
        catalog.audit(s, "user", u.id, "disable" if disabled else "enable", {})
        return _row(u, _has_password(s, u))


def set_password(catalog: Catalog, name: str, password: str) -> None:
    """Set a user's dashboard password (stored as an argon2 hash); admins only, audited."""
    digest = _hash(password)
    with catalog.session() as s:
        require(catalog, s, "users")
        u = _get(s, name)
        row = s.get(UserPassword, u.id)
        if row is None:
            s.add(UserPassword(user_id=u.id, hash=digest))
        else:
            row.hash = digest
        catalog.audit(s, "user", u.id, "set_password", {})


def verify_password(catalog: Catalog, name: str, password: str) -> str | None:
    """The user's name when ``password`` is theirs and they are enabled, else None (the same
    work is done for an unknown name)."""
    from argon2.exceptions import InvalidHashError, VerificationError

    hasher = _hasher()
    with catalog.session() as s:
        row = s.execute(
            select(User, UserPassword.hash)
            .join(UserPassword, UserPassword.user_id == User.id)
            .where(User.name == name)
        ).first()
    digest = row[1] if row is not None else _dummy(hasher)
    try:
        hasher.verify(digest, password)
    except (VerificationError, InvalidHashError):
        return None
    if row is None or row[0].disabled:
        return None
    return row[0].name


_DUMMY: dict[str, str] = {}


def _dummy(hasher: Any) -> str:
    """A hash to verify against for an unknown name (as slow as a real one)."""
    if "hash" not in _DUMMY:
        _DUMMY["hash"] = hasher.hash("not a password of anyone")
    return _DUMMY["hash"]


def any_password(catalog: Catalog) -> bool:
    """True when some user has a dashboard password."""
    with catalog.session() as s:
        return s.scalar(select(UserPassword.user_id).limit(1)) is not None


def list_users(catalog: Catalog) -> list[dict[str, Any]]:
    """Every user: name, role, login, disabled, whether they have a dashboard password."""
    with catalog.session() as s:
        with_pw = set(s.scalars(select(UserPassword.user_id))) if _can_read_passwords(s) else None
        rows = s.scalars(select(User).order_by(User.id)).all()
        return [_row(u, None if with_pw is None else u.id in with_pw) for u in rows]


def _can_read_passwords(s: Any) -> bool:
    if s.bind.dialect.name != "postgresql":
        return True
    from sqlalchemy import text

    q = text("SELECT has_table_privilege(current_user, 'user_passwords', 'SELECT')")
    return bool(s.execute(q).scalar())


def _has_password(s: Any, u: User) -> bool:
    return s.get(UserPassword, u.id) is not None


def _keep_an_admin(s: Any, u: User) -> None:
    others = s.scalar(
        select(User.id).where(User.role == "admin", User.id != u.id, User.disabled.is_(False))
    )
    if others is None:
        raise RequestError(f"{u.name} is the only admin: make another user admin first")


def _row(u: User, has_password: bool | None) -> dict[str, Any]:
    return {
        "id": u.id,
        "name": u.name,
        "role": u.role,
        "login": u.login,
        "disabled": bool(u.disabled),
        "password": has_password,
        "created_at": u.created_at.isoformat(timespec="seconds") if u.created_at else None,
    }
