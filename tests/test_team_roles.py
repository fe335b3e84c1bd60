"""Roles enforced in the core, on SQLite and on PostgreSQL (FTDB_TEST_DB): a viewer cannot
write through the CLI (nor, on PostgreSQL, with raw SQL as their database login); a reviewer
cannot accept their own run; FTDB_USER does not make anyone someone else; every write is in
the audit log with the acting user and the real login; migrations need an admin.

Team members are real database roles on PostgreSQL (uniquely named, dropped at the end:
roles are cluster-wide), connected to with trust auth; on SQLite they are names linked to
the OS login (FTDB_USER)."""

from __future__ import annotations

import json
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import create_engine, func, select, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import OperationalError, ProgrammingError

from ftdb.catalog import Catalog, PermissionDenied
from ftdb.models import AnalysisRun, AuditEntry, Maneuver, Record, Review, User
from ftdb.permissions import acting_as, login, os_login
from ftdb.runs import RunRecorder, maneuver_data
from ftdb.users import add_user
from tests.cli_run import run_cli
from tests.test_runs import _setup

AIRCRAFT = {
    "name": "team-jet",
    "geometry": {"s": 20.0, "b": 10.0, "cbar": 2.0},
    "configurations": [{"name": "cruise", "mass": 5000.0}],
}


class Team:
    """Users of one test catalog, and ``ftdb`` run as each of them."""

    def __init__(self, catalog: Catalog, url: str, monkeypatch, capsys) -> None:
        self.catalog, self.url, self.mp, self.capsys = catalog, url, monkeypatch, capsys
        self.pg = catalog.engine.dialect.name == "postgresql"
        self.tag = uuid.uuid4().hex[:8]
        self.names: list[str] = []
        self.engines: list = []

    def add(self, role: str, *, linked: bool = True) -> str:
        """A new user; on SQLite linked to the OS login (for FTDB_USER) unless not ``linked``
        (a dashboard user, another person)."""
        name = f"ftdbt_{self.tag}_{role}{len(self.names)}"
        add_user(self.catalog, name, role, login=os_login() if linked and not self.pg else None)
        self.names.append(name)
        return name

    def url_of(self, name: str) -> str:
        return make_url(self.url).set(username=name).render_as_string(hide_password=False)

    def cli(self, name: str, *args: str) -> tuple[int, str]:
        """``ftdb ARGS`` as that user: their database login, or FTDB_USER on SQLite."""
        with self.mp.context() as m:
            if self.pg:
                m.setenv("FTDB_URL", self.url_of(name))
            else:
                m.setenv("FTDB_USER", name)
            code, out, err = run_cli(self.capsys, *args)
        return code, out + err

    def engine_of(self, name: str):
        eng = create_engine(make_url(self.url_of(name)).set(drivername="postgresql+psycopg"))
        self.engines.append(eng)
        return eng

    def drop(self) -> None:
        for eng in self.engines:
            eng.dispose()
        if not (self.pg and self.names):
            return
        admin = create_engine(make_url(self.url).set(drivername="postgresql+psycopg"))
        with admin.begin() as conn:
            listed = ", ".join(f'"{n}"' for n in self.names)
            conn.execute(text(f"DROP OWNED BY {listed}"))
            conn.execute(text(f"DROP ROLE {listed}"))
        admin.dispose()


def team_of(catalog: Catalog, url: str, monkeypatch, capsys) -> Iterator[Team]:
    """A Team whose users (and database roles) go at the end."""
    t = Team(catalog, url, monkeypatch, capsys)
    try:
        yield t
    finally:
        t.drop()


@pytest.fixture
def team(catalog: Catalog, settings_env: str, monkeypatch, capsys) -> Iterator[Team]:
    yield from team_of(catalog, settings_env, monkeypatch, capsys)


def _csv(tmp_path: Path) -> Path:
    lines = ["time,alpha,q", "s,deg,deg/s"]
    lines += [f"{k * 0.02:.2f},{0.1 * k % 3:.3f},{0.05 * k % 2:.3f}" for k in range(500)]
    path = tmp_path / "t1.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def _counts(catalog: Catalog) -> tuple[int, ...]:
    with catalog.session() as s:
        return tuple(
            s.scalar(select(func.count()).select_from(m))
            for m in (Record, Maneuver, AnalysisRun, Review, AuditEntry, User)
        )


def _run_by(catalog: Catalog, author: str, mid: int) -> int:
    """A finished analysis run whose author is ``author`` (the test's admin acts for them)."""
    with (
        acting_as(author),
        RunRecorder(
            catalog,
            kind="derivatives",
            method="ee",
            inputs=[maneuver_data(catalog, mid, ["alpha"])],
        ) as r,
    ):
        r.add_estimate("CLa", 5.0, 0.1)
    return int(r.run_id)


def test_a_viewer_cannot_write_through_the_cli(team: Team, tmp_path: Path) -> None:
    cat = team.catalog
    cat.add_aircraft(AIRCRAFT)
    mid = _setup(cat)
    run_id = _run_by(cat, team.add("engineer"), mid)
    viewer = team.add("viewer")
    before = _counts(cat)
    refused = [
        ("ingest", str(_csv(tmp_path)), "--aircraft", "team-jet", "--flight", "T1"),
        ("maneuvers", "label", str(mid), "--type", "other"),
        ("runs", "review", str(run_id), "rejected", "-m", "noisy"),
        ("runs", "review", str(run_id), "accepted", "-m", "fine"),
        ("analyze", "derivatives", "--maneuvers", str(mid), "--model", "short_period"),
        ("users", "add", "someone", "--role", "admin"),
        ("users", "set-role", viewer, "admin"),
        ("db", "upgrade"),
    ]
    for args in refused:
        code, out = team.cli(viewer, *args)
        assert code != 0, (args, out)
        assert f"{viewer} (viewer) may not" in out, (args, out)
        assert "Traceback" not in out and len(out.strip().splitlines()) == 1, (args, out)
    assert _counts(cat) == before  # nothing written, not even half
    code, out = team.cli(viewer, "users", "whoami", "--json")
    assert code == 0 and json.loads(out)["role"] == "viewer"  # reading works


def test_a_reviewer_cannot_accept_their_own_run(team: Team) -> None:
    cat = team.catalog
    cat.add_aircraft(AIRCRAFT)
    mid = _setup(cat)
    ann, bob, eve = team.add("reviewer"), team.add("reviewer"), team.add("engineer")
    run_id = _run_by(cat, ann, mid)
    with cat.session() as s:
        assert s.get(AnalysisRun, run_id).created_by == ann
    code, out = team.cli(ann, "runs", "review", str(run_id), "accepted", "-m", "mine, fine")
    assert code != 0 and "its author cannot accept it (four eyes)" in out, out
    with pytest.raises(PermissionDenied, match="four eyes"):  # through the API too
        from ftdb.reviews import add_review

        add_review(cat, run_id, "accepted", "ok", user=ann)
    code, out = team.cli(eve, "runs", "review", str(run_id), "accepted", "-m", "fine")
    assert code != 0 and "may not accept runs: needs role reviewer" in out, out
    code, out = team.cli(ann, "runs", "review", str(run_id), "rejected", "-m", "redo it")
    assert code == 0, out  # an author may reject their own run
    code, out = team.cli(bob, "runs", "review", str(run_id), "accepted", "-m", "fits well")
    if team.pg:  # another database login: another person
        assert code == 0, out
        with cat.session() as s:
            rev = s.scalars(select(Review).order_by(Review.id.desc())).first()
            assert (rev.verdict, s.get(User, rev.reviewer_id).name) == ("accepted", bob)
    else:  # on SQLite both names are the same OS login: the same person
        assert code != 0 and "four eyes" in out, out


def test_ftdb_user_does_not_make_anyone_someone_else(team: Team) -> None:
    cat = team.catalog
    cat.add_aircraft(AIRCRAFT)
    mid = _setup(cat)
    chief = "Chief Test Pilot"
    with cat.session() as s:  # the real chief test pilot: another login
        s.add(User(name=chief, role="reviewer", login="cpilot"))
    run_id = _run_by(cat, team.add("engineer"), mid)
    with team.mp.context() as m:
        m.setenv("FTDB_USER", chief)
        code, out, err = run_cli(team.capsys, "runs", "review", str(run_id), "accepted", "-m", "x")
    if team.pg:  # ignored: the identity is the database login (the test's admin)
        assert code == 0, out + err
        with cat.session() as s:
            rev = s.scalars(select(Review)).one()
            assert s.get(User, rev.reviewer_id).name == login(cat) != chief
    else:
        assert code != 0 and f"user {chief!r} is not yours" in out + err
        with cat.session() as s:
            assert s.scalars(select(Review)).all() == []


def test_every_write_is_audited_with_the_real_identity(team: Team, tmp_path: Path) -> None:
    cat = team.catalog
    cat.add_aircraft(AIRCRAFT)
    eng, rev = team.add("engineer"), team.add("reviewer", linked=False)
    code, out = team.cli(eng, "ingest", str(_csv(tmp_path)), "--aircraft", "team-jet",
                         "--flight", "T1", "--json")  # fmt: skip
    assert code == 0, out
    with cat.session() as s:
        (record,) = s.scalars(select(Record)).all()
        assert record.ingested_by == eng
        mid = s.scalars(select(Maneuver.id).where(Maneuver.record_id == record.id)).first()
    if mid is None:  # no maneuver detected in the sample: one added by hand
        with acting_as(eng), cat.session() as s:
            from ftdb.maneuvers import ManeuverSpec, add_maneuvers

            (m,) = add_maneuvers(s, s.get(Record, record.id), [ManeuverSpec(1.0, 5.0, "other")])
            mid = m.id
    code, out = team.cli(eng, "maneuvers", "label", str(mid), "--notes", "gusty")
    assert code == 0, out
    run_id = _run_by(cat, eng, mid)
    if team.pg:  # the reviewer's own login
        code, out = team.cli(rev, "runs", "review", str(run_id), "accepted", "-m", "fits")
        assert code == 0, out
    else:  # another person on SQLite: through the dashboard, i.e. its login acting for them
        from ftdb.reviews import add_review

        add_review(cat, run_id, "accepted", "fits", user=rev)
    real = {eng: eng, rev: rev} if team.pg else {eng: os_login(), rev: os_login()}
    with cat.session() as s:
        entries = s.scalars(select(AuditEntry).order_by(AuditEntry.id)).all()
        got = {(e.entity, e.action): (e.user_name, e.login) for e in entries}
        (review,) = s.scalars(select(Review)).all()
        assert s.get(User, review.reviewer_id).name == rev
    assert got[("record", "ingest")] == (eng, real[eng])
    assert got[("maneuver", "relabel")] == (eng, real[eng])
    assert got[("review", "create")] == (rev, real[rev])
    # the run was made by this test's login acting for the engineer: that login is recorded
    assert got[("analysis_run", "create")] == (eng, login(cat) if team.pg else real[eng])
    assert got[("user", "create")][0] == login(cat) if team.pg else cat.user
    # The run itself: its author is the engineer (recorded on the row, not by a variable).
    with cat.session() as s:
        assert s.get(AnalysisRun, run_id).created_by == eng


def test_raw_sql_as_a_viewer_is_refused_by_postgresql(team: Team) -> None:
    if not team.pg:
        pytest.skip("database GRANTs: PostgreSQL only (SQLite has no logins)")
    cat = team.catalog
    cat.add_aircraft(AIRCRAFT)
    viewer, eng = team.add("viewer"), team.add("engineer")
    statements = {
        viewer: [
            "INSERT INTO users (name, role, created_at) VALUES ('x', 'admin', now())",
            "UPDATE aircraft SET type = 'hacked'",
            "DELETE FROM aircraft",
            "SELECT * FROM user_passwords",
        ],
        eng: [
            "UPDATE users SET role = 'admin'",
            "DELETE FROM audit_log",
            "UPDATE reviews SET verdict = 'accepted'",
            "SELECT * FROM user_passwords",
        ],
    }
    for name, sqls in statements.items():
        eng_ = team.engine_of(name)
        for sql in sqls:
            with pytest.raises(ProgrammingError, match="permission denied"), eng_.begin() as c:
                c.execute(text(sql))
        with eng_.connect() as c:  # reading is allowed
            assert c.execute(text("SELECT name FROM aircraft")).scalar() == "team-jet"
    with team.engine_of(eng).begin() as c:  # an engineer writes catalog tables
        c.execute(text("UPDATE aircraft SET type = 'trainer'"))
    # A new role brings its GRANTs; a disabled user can no longer log in.
    from ftdb.users import set_disabled, set_role

    set_role(cat, viewer, "engineer")
    with team.engine_of(viewer).begin() as c:
        c.execute(text("UPDATE aircraft SET type = 'glider'"))
    set_disabled(cat, eng)
    with pytest.raises(OperationalError, match="not permitted to log in"):
        team.engine_of(eng).connect()


def test_a_viewer_lists_runs_while_a_dead_run_waits_for_a_writer(team: Team) -> None:
    """The sweep of abandoned runs is a write: a PostgreSQL viewer's `runs list` leaves a dead
    run for the next writer instead of failing on the database's permission error."""
    if not team.pg:
        pytest.skip("database GRANTs: PostgreSQL only")
    from sqlalchemy import update

    cat = team.catalog
    with RunRecorder(cat, kind="derivatives", method="ee", inputs=[]) as r:
        r.add_estimate("CLa", 5.0, 0.1)
    with cat.engine.begin() as c:  # as if its process had died on this host
        c.execute(update(AnalysisRun).where(AnalysisRun.id == r.run_id)
                  .values(status="running", pid=2**22 + 12345))  # fmt: skip
    viewer = team.add("viewer")
    code, out = team.cli(viewer, "runs", "list", "--json")
    assert code == 0, out
    with cat.session() as s:
        assert s.get(AnalysisRun, r.run_id).status == "running"
    code, out = team.cli(team.add("engineer"), "runs", "sweep", "--json")
    assert code == 0, out
    with cat.session() as s:
        assert s.get(AnalysisRun, r.run_id).status == "abandoned"
