"""`ftdb db downgrade`: an explicit revision, a plan with row counts, a confirmation."""

from __future__ import annotations

import pytest
from alembic.script import ScriptDirectory
from sqlalchemy import func, select

from ftdb import migrate
from ftdb.catalog import Catalog
from ftdb.models import AnalysisRun, User
from ftdb.runs import RunRecorder
from tests.cli_run import run_cli


def _users(cat: Catalog) -> int:
    with cat.session() as s:
        return int(s.scalar(select(func.count()).select_from(User)))


def test_downgrade_without_revision_changes_nothing(catalog: Catalog, capsys) -> None:
    with catalog.session() as s:
        catalog.get_user(s, "pilot")
    users = _users(catalog)
    head = migrate.current(catalog.engine)
    code, _, err = run_cli(capsys, "db", "downgrade")
    assert code == 2 and "Missing argument" in err
    assert migrate.current(catalog.engine) == head
    assert _users(catalog) == users >= 1


def test_downgrade_minus_one_parses_and_asks(catalog: Catalog, capsys) -> None:
    head = migrate.current(catalog.engine)
    code, out, err = run_cli(capsys, "db", "downgrade", "-1")
    assert code == 2 and "add --yes" in err  # stdin is not a terminal: nothing done
    assert f"from {head} to " in out
    assert migrate.current(catalog.engine) == head
    code, out, err = run_cli(capsys, "db", "downgrade", "-1", "--yes")
    assert code == 0, err
    below = ScriptDirectory.from_config(migrate.alembic_config("sqlite://")).get_revision(head)
    assert migrate.current(catalog.engine) == below.down_revision


def test_downgrade_plan_counts_what_is_dropped(catalog: Catalog, capsys) -> None:
    with RunRecorder(catalog, kind="derivatives"):
        pass
    with catalog.session() as s:
        catalog.get_user(s, "pilot")
    users = _users(catalog)
    plan = migrate.downgrade_plan(catalog.engine, "0002")
    assert plan.target == "0002" and plan.steps[-1][0] == "0003"
    assert plan.columns["analysis_runs.pid"] == 1
    assert plan.columns["analysis_runs.heartbeat_at"] == 1
    assert plan.loses_data
    code, out, err = run_cli(capsys, "db", "downgrade", "0002", "--yes")
    assert code == 0, err
    assert "drop column analysis_runs.pid (1 values)" in out
    assert "undo 0003: runs heartbeat" in out
    assert migrate.current(catalog.engine) == "0002"
    code, out, err = run_cli(capsys, "db", "downgrade", "base", "--yes")
    assert code == 0, err
    assert f"drop table users ({users} rows)" in out and "drop table analysis_runs (1 rows)" in out
    assert migrate.current(catalog.engine) is None
    migrate.upgrade(catalog.engine)
    with catalog.session() as s:
        assert s.scalar(select(func.count()).select_from(AnalysisRun)) == 0


@pytest.mark.parametrize(
    ("revision", "says"),
    [
        ("nonesuch", "unknown revision"),
        ("-99", "only"),
        ("head", "already"),
        ("--yess", "no such option"),
    ],  # fmt: skip
)
def test_downgrade_refuses_what_cannot_be_right(
    catalog: Catalog, capsys, revision: str, says: str
) -> None:
    head = migrate.current(catalog.engine)
    code, _, err = run_cli(capsys, "db", "downgrade", revision, "--yes")
    assert code == 2 and says in err, err
    code, _, err = run_cli(capsys, "db", "downgrade", head, "--yes")
    assert code == 2 and "already" in err
    assert migrate.current(catalog.engine) == head
