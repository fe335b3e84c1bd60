"""Who is acting on the catalog, and what their role allows: every write is checked here.

Identity:

- **PostgreSQL**: the database login (``current_user``). ``FTDB_USER`` is not read: nobody
  acts as someone else by setting a variable; the database enforces each login's GRANTs
  (``ftdb.db_roles``).
- **SQLite** (one file, one OS account): the OS login. ``FTDB_USER`` (or ``user`` in
  ``ftdb.toml``) may name it: a name nobody uses yet becomes an alias of this login, with
  the role of the login's own user; a name that belongs to another login, or an existing
  user not linked to this login, is refused.
- **Acting for a user** (the dashboard after a login, ``user=`` of the API functions): only
  an admin may act for someone else; on PostgreSQL the transaction then switches to that
  user's database role (``SET LOCAL ROLE``), so the database checks their GRANTs too.

Roles rank ``viewer < engineer < reviewer < admin`` (:data:`ftdb.vocab.ROLES`); each action
of :data:`ACTIONS` needs at least one role. A refusal is a :class:`PermissionDenied` of one
line: who, what, which role is needed. Every flush of a catalog session with changes is
checked (:func:`install`), so no write through the Catalog API escapes the check.
"""

from __future__ import annotations

import getpass
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import TYPE_CHECKING, Any

from sqlalchemy import event, inspect, select, text
from sqlalchemy.orm import Session, sessionmaker

from ftdb.catalog import PermissionDenied
from ftdb.models import Review, User
from ftdb.models.people import UserPassword
from ftdb.vocab import ROLES

if TYPE_CHECKING:
    from ftdb.catalog import Catalog

ROLE_RANK: dict[str, int] = {r: i for i, r in enumerate(ROLES)}

#: Action -> the least role that may do it.
ACTIONS: dict[str, str] = {
    "read": "viewer",
    "ingest": "engineer",
    "relabel": "engineer",
    "analyse": "engineer",
    "design": "engineer",
    "edit": "engineer",  # any other change of catalog rows (aircraft, test points, ...)
    "delete": "engineer",
    "move": "engineer",
    "flag": "engineer",  # review a run as rejected or repeat
    "accept": "reviewer",  # accept a run or an estimate (never one's own run)
    "users": "admin",
    "migrate": "admin",
    "maintain": "admin",  # store gc, backups and restores
}

_ACTING: ContextVar[str | None] = ContextVar("ftdb_acting_as", default=None)
_KEY = "ftdb_users"  # Session.info: requested name -> checked User row
_RESOLVING = "ftdb_resolving"  # Session.info: ids of the rows the resolution itself writes
_DEFERRED = "ftdb_deferred"  # Session.info: actions of other rows flushed while resolving


@contextmanager
def acting_as(name: str | None) -> Iterator[None]:
    """Within the block, catalog writes act for ``name`` (None: the login itself), as the
    dashboard does for its signed-in user; allowed only when the login is an admin."""
    token = _ACTING.set(name)
    try:
        yield
    finally:
        _ACTING.reset(token)


def is_postgres(catalog: Catalog) -> bool:
    return catalog.engine.dialect.name == "postgresql"


def os_login() -> str:
    """The OS login name ("unknown" when the container has none)."""
    try:
        return getpass.getuser()
    except Exception:  # noqa: BLE001 - no login name in some containers
        return "unknown"


def login(catalog: Catalog) -> str:
    """The real login: PostgreSQL ``current_user`` (asked once per catalog), else the OS
    login."""
    cached = catalog.__dict__.get("_login")
    if cached is None:
        if is_postgres(catalog):
            with catalog.engine.connect() as conn:
                cached = str(conn.execute(text("SELECT current_user")).scalar_one())
        else:
            cached = os_login()
        catalog.__dict__["_login"] = cached
    return cached


def own_name(catalog: Catalog) -> str:
    """The name this process works under without acting for anyone: the database login on
    PostgreSQL; on SQLite the settings' user (FTDB_USER, an alias) or the OS login."""
    if is_postgres(catalog):
        return login(catalog)
    return catalog.settings.user or login(catalog)


def identity(catalog: Catalog, user: str | None = None) -> str:
    """The name writes are recorded under: ``user``, else the :func:`acting_as` name, else
    :func:`own_name` (not yet checked: :func:`acting_user` checks it)."""
    return user or _ACTING.get() or own_name(catalog)


@contextmanager
def _resolving(s: Session) -> Iterator[None]:
    if _RESOLVING in s.info:  # nested: the outer block ends it
        yield
        return
    s.info[_RESOLVING] = set()
    try:
        yield
    finally:
        s.info.pop(_RESOLVING, None)


def _write_user(s: Session, row: User) -> User:
    """Flush a users row the resolution creates or links (not checked: it is the check)."""
    s.info[_RESOLVING].add(id(row))
    s.add(row)
    s.flush()
    return row


def _by_name(s: Session, name: str) -> User | None:
    return s.scalar(select(User).where(User.name == name))


def _no_users(s: Session) -> bool:
    return s.scalar(select(User.id).limit(1)) is None


def _own_user(catalog: Catalog, s: Session) -> User:
    """The checked row of :func:`own_name` (created on SQLite; see the module docstring)."""
    name, real = own_name(catalog), login(catalog)
    row = _by_name(s, name)
    if is_postgres(catalog):
        if row is None and _no_users(s):  # a new catalog: the one who creates it is admin
            row = _write_user(s, User(name=name, role="admin", login=name))
        if row is None:
            raise PermissionDenied(
                f"database login {name!r} is not a user of this catalog: an admin runs "
                f"`ftdb users add {name} --role ROLE`"
            )
        return row
    if row is not None:
        if row.login not in (None, real) or (row.login is None and name != real):
            raise PermissionDenied(
                f"user {name!r} is not yours (you are OS login {real!r}): unset FTDB_USER "
                f"(or `user` in ftdb.toml), or pick a name nobody uses"
            )
        if row.login is None:
            row.login = real
            _write_user(s, row)
        return row
    mine = [u for u in s.scalars(select(User).where((User.name == real) | (User.login == real)))]
    active = [u for u in mine if not u.disabled]
    if mine and not active:
        raise PermissionDenied(f"OS login {real!r} is disabled in this catalog")
    if active:
        role = max((u.role for u in active), key=lambda r: ROLE_RANK.get(r, 0))
    else:
        role = "admin" if _no_users(s) else "engineer"
    return _write_user(s, User(name=name, role=role, login=real))


def acting_user(catalog: Catalog, s: Session, user: str | None = None) -> User:
    """The checked users row of who acts in session ``s`` (see the module docstring); cached
    for the session. PermissionDenied when the identity cannot be right."""
    name = identity(catalog, user)
    cache: dict[str, User] = s.info.setdefault(_KEY, {})
    if name in cache:
        return cache[name]
    with _resolving(s):
        own = _own_user(catalog, s)
        row = own
        if name != own.name:
            if own.role != "admin" or own.disabled:
                raise PermissionDenied(
                    f"{own.name} ({own.role}) may not act as {name!r}: only an admin may "
                    "act for another user (the dashboard's login)"
                )
            row = _by_name(s, name)
            if row is None:  # an admin names a new user: created as an engineer
                row = _write_user(s, User(name=name, role="engineer"))
            if is_postgres(catalog) and _pg_role_exists(s, name):
                try:
                    with s.begin_nested():
                        s.execute(text(f"SET LOCAL ROLE {quote_ident(name)}"))
                except Exception as exc:  # noqa: BLE001 - the database's refusal
                    raise PermissionDenied(
                        f"login {own.name!r} may not act as {name!r} on the database "
                        f"(GRANT {quote_ident(name)} TO {quote_ident(own.name)})"
                    ) from exc
        if row.disabled:
            raise PermissionDenied(f"user {row.name!r} is disabled in this catalog")
    cache[name] = row
    for action in s.info.pop(_DEFERRED, ()):
        _check_role(row, action)
    return row


def needed_role(action: str) -> str:
    if action not in ACTIONS:
        raise ValueError(f"unknown action {action!r}; known: {', '.join(ACTIONS)}")
    return ACTIONS[action]


def allows(role: str, action: str) -> bool:
    """True when ``role`` may do ``action``."""
    return ROLE_RANK.get(role, -1) >= ROLE_RANK[needed_role(action)]


def require(catalog: Catalog, s: Session, action: str, *, user: str | None = None) -> User:
    """The acting user, who must have a role allowing ``action``; else PermissionDenied."""
    u = acting_user(catalog, s, user)
    _check_role(u, action)
    return u


#: How a refusal names each action.
ACTION_WORDS: dict[str, str] = {
    "edit": "change the catalog",
    "analyse": "run analyses",
    "flag": "reject runs or ask for a repeat",
    "accept": "accept runs",
    "users": "manage users",
    "migrate": "migrate the catalog",
    "maintain": "run maintenance (store gc, backup, restore)",
    "delete": "delete records or flights",
    "move": "move records",
    "design": "store input designs",
}


def _stored_role(u: User) -> str:
    """The role as stored (a role changed in this transaction counts after the commit)."""
    deleted = inspect(u).attrs.role.history.deleted
    return str(deleted[0]) if deleted else u.role


def _check_role(u: User, action: str) -> None:
    role = _stored_role(u)
    if not allows(role, action):
        need = needed_role(action)
        raise PermissionDenied(
            f"{u.name} ({role}) may not {ACTION_WORDS.get(action, action)}: needs role "
            f"{need} or higher (an admin runs `ftdb users set-role {u.name} {need}`)"
        )


def check(catalog: Catalog, action: str, *, user: str | None = None) -> str:
    """:func:`require` in a session of its own (refuse before any work); returns the name."""
    catalog.require_current()
    with catalog.session() as s:
        return require(catalog, s, action, user=user).name


def check_four_eyes(s: Session, author: str | None, reviewer: User, what: str) -> None:
    """PermissionDenied when ``reviewer`` is the author of what they accept: the same user,
    or (SQLite) another name of the same OS login."""
    if not author:
        return
    same = author == reviewer.name
    if not same and reviewer.login:
        row = _by_name(s, author)
        same = row is not None and reviewer.login in (row.login, row.name)
    if same:
        who = reviewer.name if author == reviewer.name else f"{author}, the same login as you,"
        raise PermissionDenied(
            f"{who} made {what}: its author cannot accept it (four eyes); another reviewer "
            "must, or reject it"
        )


def _pg_role_exists(s: Session, name: str) -> bool:
    q = text("SELECT 1 FROM pg_roles WHERE rolname = :n")
    return s.execute(q, {"n": name}).first() is not None


def quote_ident(name: str) -> str:
    """A PostgreSQL identifier in double quotes (embedded quotes doubled)."""
    return '"' + name.replace('"', '""') + '"'


# -- the check on every flush -------------------------------------------------------------


def _action_for(objs: list[Any]) -> str:
    if any(isinstance(o, User | UserPassword) for o in objs):
        return "users"
    if any(isinstance(o, Review) and o.verdict == "accepted" for o in objs):
        return "accept"
    return "edit"


def _before_flush(s: Session, _ctx: Any, _instances: Any) -> None:
    catalog = s.info.get("ftdb_catalog")
    if catalog is None:
        return
    objs = [*s.new, *s.dirty, *s.deleted]
    ours = s.info.get(_RESOLVING)
    if ours is not None:  # the caller's rows flushed with ours: checked once resolved
        objs = [o for o in objs if id(o) not in ours]
        if objs:
            s.info.setdefault(_DEFERRED, []).append(_action_for(objs))
        return
    if objs:
        require(catalog, s, _action_for(objs))


def _orm_execute(state: Any) -> None:
    s = state.session
    catalog = s.info.get("ftdb_catalog")
    if catalog is None or s.info.get(_RESOLVING) is not None:
        return
    if state.is_insert or state.is_update or state.is_delete:
        require(catalog, s, "edit")


def install(factory: sessionmaker[Session]) -> None:
    """Check the acting user's role on every flush and bulk write of ``factory``'s sessions
    that carry a catalog (``Session.info["ftdb_catalog"]``)."""
    event.listen(factory, "before_flush", _before_flush)
    event.listen(factory, "do_orm_execute", _orm_execute)
