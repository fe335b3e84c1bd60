"""`ftdb users` (SQLite and PostgreSQL): the creator of a catalog is its admin; passwords are
asked twice and stored only as argon2 hashes; a disabled user cannot sign in or write; the
only admin cannot demote or disable themselves; unknown roles and names are refused."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from sqlalchemy import select

from ftdb.catalog import Catalog, PermissionDenied
from ftdb.models.people import UserPassword
from ftdb.permissions import acting_as
from ftdb.users import verify_password
from tests.test_team_roles import Team, team_of

PASSWORD = "correct horse battery"


@pytest.fixture
def team(catalog: Catalog, settings_env: str, monkeypatch, capsys) -> Iterator[Team]:
    from argon2 import PasswordHasher

    import ftdb.users

    monkeypatch.setattr(  # small costs: the same calls as the library's defaults
        ftdb.users, "PASSWORD_HASHER", PasswordHasher(time_cost=1, memory_cost=8192)
    )
    yield from team_of(catalog, settings_env, monkeypatch, capsys)


def test_users_commands(team: Team, monkeypatch) -> None:
    cat = team.catalog
    me = cat.user
    code, out = team.cli(me, "users", "list", "--json")
    assert code == 0 and [(u["name"], u["role"]) for u in json.loads(out)] == [(me, "admin")]
    name = f"ftdbt_{team.tag}_ann"
    team.names.append(name)  # dropped at the end (PostgreSQL)
    answers = iter([PASSWORD, "something else"])
    monkeypatch.setattr("typer.prompt", lambda *a, **k: next(answers))
    code, out = team.cli(me, "users", "add", name, "--role", "reviewer", "--password")
    assert code == 2 and "the two passwords differ" in out
    answers = iter([PASSWORD, PASSWORD])
    code, out = team.cli(me, "users", "add", name, "--role", "reviewer", "--password")
    assert code == 0 and f"user {name} added as reviewer" in out, out
    with cat.session() as s:
        (stored,) = s.scalars(select(UserPassword.hash)).all()
    assert stored.startswith("$argon2id$") and PASSWORD not in stored
    assert verify_password(cat, name, PASSWORD) == name
    assert verify_password(cat, name, "wrong password") is None
    assert verify_password(cat, "nobody", PASSWORD) is None
    for args, message in [
        (("users", "set-role", name, "pilot"), "role must be one of viewer, engineer"),
        (("users", "set-role", "nobody", "viewer"), "unknown user 'nobody'"),
        (("users", "set-role", me, "viewer"), "the only admin"),
        (("users", "disable", me), "the only admin"),
        (("users", "add", name), "exists"),
    ]:
        code, out = team.cli(me, *args)
        assert code == 2 and message in out, (args, out)
    code, out = team.cli(me, "users", "disable", name)
    assert code == 0, out
    assert verify_password(cat, name, PASSWORD) is None  # a disabled user cannot sign in
    with pytest.raises(PermissionDenied, match="is disabled"), acting_as(name):
        cat.add_aircraft({"name": "x", "geometry": {"s": 1.0, "b": 1.0, "cbar": 1.0}})
    code, out = team.cli(me, "users", "enable", name)
    assert code == 0 and "enabled as reviewer" in out
    assert verify_password(cat, name, PASSWORD) == name
