"""Sign-in for the dashboard: who the session is, so that reviews, labels and uploads record
that user (the core checks their role: ``ftdb.permissions.acting_as``).

``FTDB_DASHBOARD_LOGIN`` decides:

- ``auto`` (default): a sign-in form (user name and the password set with ``ftdb users add
  NAME --password`` or ``ftdb users set-password``) on PostgreSQL, and on SQLite as soon as
  any user has a password; a SQLite catalog where nobody has one (a single local user) opens
  as the dashboard's own login;
- ``password``: always the form;
- ``oidc``: Streamlit's ``st.login`` with the provider configured in ``.streamlit/secrets.toml``
  (``[auth]``); the e-mail address the provider returns must be the name of an ftdb user;
- ``off``: no sign-in (SQLite only; refused on PostgreSQL).

The dashboard's own login (FTDB_URL's database login on PostgreSQL, the OS login on SQLite)
must be an admin: it acts for the signed-in user, and on PostgreSQL switches to their database
role for every write.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import streamlit as st

from ftdb.permissions import acting_as, is_postgres

MODES = ("auto", "password", "oidc", "off")
SESSION_KEY = "ftdb_user"
#: Seconds added per failed attempt in one browser session (at most MAX_DELAY_S).
DELAY_S, MAX_DELAY_S = 0.5, 5.0


def mode() -> str:
    """FTDB_DASHBOARD_LOGIN, checked."""
    value = os.environ.get("FTDB_DASHBOARD_LOGIN", "auto").strip().lower() or "auto"
    if value not in MODES:
        raise ValueError(f"FTDB_DASHBOARD_LOGIN={value!r}: use one of {', '.join(MODES)}")
    return value


def _catalog() -> Any:
    from app.dashboard import data

    return data.catalog()


def _needs_password(cat: Any, how: str) -> bool:
    if how == "password":
        return True
    if how == "off":
        if is_postgres(cat):
            raise ValueError(
                "FTDB_DASHBOARD_LOGIN=off is for a single local user on SQLite; on "
                "PostgreSQL everyone signs in"
            )
        return False
    from ftdb.users import any_password

    return is_postgres(cat) or any_password(cat)


def _password_form(cat: Any) -> None:
    from ftdb.users import verify_password

    st.title("ftdb review")
    st.caption("Sign in with your ftdb user name and dashboard password.")
    with st.form("ftdb_login"):
        name = st.text_input("User name", key="login_name")
        password = st.text_input("Password", type="password", key="login_password")
        submitted = st.form_submit_button("Sign in")
    if submitted:
        fails = int(st.session_state.get("login_fails", 0))
        time.sleep(min(MAX_DELAY_S, DELAY_S * fails))
        who = verify_password(cat, name.strip(), password)
        if who is None:
            st.session_state["login_fails"] = fails + 1
            st.error("Unknown user, wrong password or disabled user.")
        else:
            st.session_state[SESSION_KEY] = who
            st.session_state.pop("login_fails", None)
            st.rerun()


def _oidc_user(cat: Any) -> str | None:
    """The signed-in provider user's ftdb name (their e-mail), or None after showing why."""
    from sqlalchemy import select

    from ftdb.models import User

    if not st.user.is_logged_in:
        st.title("ftdb review")
        st.button("Sign in with your organisation", on_click=st.login)
        return None
    email = str(st.user.get("email") or "")
    with cat.session() as s:
        u = s.scalar(select(User).where(User.name == email))
    if u is None or u.disabled:
        st.error(f"{email or 'this account'} is not an ftdb user here; ask an admin.")
        st.button("Sign out", on_click=st.logout)
        return None
    return u.name


def signed_in() -> str | None:
    """The session's user; draws the sign-in and stops the script run when there is none.
    None: no sign-in (the dashboard's own login acts)."""
    cat = _catalog()
    try:
        how = mode()
        if how != "oidc" and not _needs_password(cat, how):
            return None
    except ValueError as exc:
        st.error(str(exc))
        st.stop()
    if how == "oidc":
        who = _oidc_user(cat)
        if who is None:
            st.stop()
        return who
    who = st.session_state.get(SESSION_KEY)
    if who is None:
        _password_form(cat)
        st.stop()
    return str(who)


def _sidebar(who: str) -> None:
    from ftdb.catalog import PermissionDenied
    from ftdb.permissions import acting_user

    cat = _catalog()
    try:
        with cat.session() as s:
            role = acting_user(cat, s, who).role
    except PermissionDenied as exc:  # e.g. the dashboard's own login is not an admin
        st.error(str(exc))
        st.stop()
    st.sidebar.caption(f"Signed in as **{who}** ({role})")
    if st.sidebar.button("Sign out", key="login_sign_out"):
        st.session_state.pop(SESSION_KEY, None)
        if mode() == "oidc":
            st.logout()
        st.rerun()


@contextmanager
def session_identity() -> Iterator[str | None]:
    """Within the block, catalog writes act for the signed-in user (see :func:`signed_in`)."""
    who = signed_in()
    if who is not None:
        _sidebar(who)
    with acting_as(who):
        yield who


def guard(render: Callable[[], Any]) -> None:
    """Run a page (or st.navigation's run) as the signed-in user."""
    with session_identity():
        render()
