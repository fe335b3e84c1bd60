"""The dashboard behind its sign-in (AppTest, SQLite and PostgreSQL): no page before a valid
password, the signed-in user is who reviews (audited with the dashboard's real login), a
signed-in viewer writes nothing (and on PostgreSQL the database itself refuses their writes:
the dashboard switches to their role)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlalchemy import select, text
from sqlalchemy.exc import ProgrammingError

pytest.importorskip("streamlit")
from streamlit.testing.v1 import AppTest  # noqa: E402

from app.dashboard import sample  # noqa: E402
from ftdb.catalog import Catalog  # noqa: E402
from ftdb.models import AuditEntry, Review, User  # noqa: E402
from ftdb.permissions import acting_as, acting_user, login  # noqa: E402
from ftdb.users import set_password  # noqa: E402
from tests.test_dashboard_reviews import _submit  # noqa: E402
from tests.test_team_roles import Team, team_of  # noqa: E402

PASSWORD = "correct horse battery"


@pytest.fixture
def team(catalog: Catalog, settings_env: str, monkeypatch, capsys) -> Iterator[Team]:
    yield from team_of(catalog, settings_env, monkeypatch, capsys)


@pytest.fixture(autouse=True)
def _quick_hashes(monkeypatch) -> None:
    """argon2 with small costs (the product uses the library's defaults, ~1 s per hash on a
    busy machine); hashing and verifying are the same calls."""
    from argon2 import PasswordHasher

    import ftdb.users

    quick = PasswordHasher(time_cost=1, memory_cost=8192, parallelism=1)
    monkeypatch.setattr(ftdb.users, "PASSWORD_HASHER", quick)


def _app(page: str = "estimates") -> AppTest:
    """One page run as main.py runs it: behind app.dashboard.login.guard."""
    script = (
        "from app.dashboard import login\n"
        f"from app.dashboard.views.{page} import render\n"
        "login.guard(render)\n"
    )
    return AppTest.from_string(script, default_timeout=60)


def _sign_in(at: AppTest, name: str, password: str) -> AppTest:
    at.text_input(key="login_name").set_value(name)
    at.text_input(key="login_password").set_value(password)
    [b for b in at.button if b.label == "Sign in"][0].click().run()
    return at


def _reviews(catalog: Catalog) -> list[tuple]:
    with catalog.session() as s:
        rows = s.execute(select(Review, User.name).join(User, User.id == Review.reviewer_id))
        return [(r.run_id, r.verdict, name) for r, name in rows.tuples()]


def test_sign_in_gates_the_pages_and_reviews_carry_the_signed_in_user(
    team: Team, monkeypatch
) -> None:
    cat = team.catalog
    ids = sample.fill(cat, n_flights=1, n_maneuvers=10, n_runs=3)
    alice, vic = team.add("reviewer"), team.add("viewer")
    for name in (alice, vic):
        set_password(cat, name, PASSWORD)
    before = _reviews(cat)
    at = _app().run()
    assert not at.exception
    assert "es_run" not in [s.key for s in at.selectbox]  # no page before signing in
    _sign_in(at, alice, "wrong password")
    assert any("wrong password" in e.value for e in at.error)
    assert "es_run" not in [s.key for s in at.selectbox]
    # A signed-in viewer sees the page but a write is refused, in one line.
    _sign_in(at, vic, PASSWORD)
    assert not at.exception and any(f"Signed in as **{vic}**" in c.value for c in at.caption)
    _submit(at, ids.run_ids[0], "rejected", "noisy")
    assert any(f"{vic} (viewer) may not" in e.value for e in at.error), at.error
    assert _reviews(cat) == before
    # Signed out, then in as the reviewer: the review is recorded as theirs, with the
    # dashboard's real login.
    at.sidebar.button(key="login_sign_out").click().run()
    assert "es_run" not in [s.key for s in at.selectbox]
    _sign_in(at, alice, PASSWORD)
    _submit(at, ids.run_ids[0], "accepted", "fits well")
    assert not at.exception and not at.error, [e.value for e in at.error]
    assert _reviews(cat)[len(before) :] == [(ids.run_ids[0], "accepted", alice)]
    with cat.session() as s:
        entry = s.scalars(select(AuditEntry).where(AuditEntry.entity == "review")).all()[-1]
    assert (entry.user_name, entry.login) == (alice, login(cat))


def test_postgresql_refuses_a_signed_in_viewers_raw_writes(team: Team) -> None:
    if not team.pg:
        pytest.skip("database roles: PostgreSQL only")
    cat = team.catalog
    sample.fill(cat, n_flights=1, n_maneuvers=5, n_runs=1)
    vic = team.add("viewer")
    with acting_as(vic), cat.session() as s:  # what every dashboard write does for vic
        acting_user(cat, s)
        assert s.execute(text("SELECT current_user")).scalar() == vic
        with pytest.raises(ProgrammingError, match="permission denied"):
            s.execute(text("UPDATE aircraft SET type = 'x'"))


def test_sqlite_without_passwords_opens_without_sign_in(catalog: Catalog, monkeypatch) -> None:
    if catalog.engine.dialect.name != "sqlite":
        pytest.skip("the single-user case is SQLite's")
    sample.fill(catalog, n_flights=1, n_maneuvers=5, n_runs=1)
    at = _app().run()
    assert not at.exception and "es_run" in [s.key for s in at.selectbox]
    monkeypatch.setenv("FTDB_DASHBOARD_LOGIN", "password")  # asked for: the form
    at = _app().run()
    assert "es_run" not in [s.key for s in at.selectbox] and at.text_input(key="login_name")
