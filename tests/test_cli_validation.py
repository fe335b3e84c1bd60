"""Validation at the edge: every request that cannot be right fails before any work with ONE
line (exit code 2) that names the option, file or key and how to fix it, and leaves the
catalog and the store exactly as they were. Runs on SQLite and, with FTDB_TEST_DB, PostgreSQL.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from sqlalchemy import func, select

from ftdb.catalog import Catalog
from ftdb.models import AuditEntry, Campaign, Configuration, RunInput
from tests.catalog_fill import fill
from tests.cli_run import run_cli
from tests.ingest_fixtures import snapshot

# argv, fragments the one line must contain
CASES: list[tuple[tuple[str, ...], tuple[str, ...]]] = [
    (("maneuvers", "query", "--type", "bogus"), ("unknown maneuver type 'bogus'", "known: trim")),
    (("maneuvers", "query", "-t", "short_perod"), ("did you mean 'short_period'?",)),
    (("maneuvers", "query", "--alt", "7000:1000"), ("--alt range 7000:1000 is inverted",)),
    (("maneuvers", "query", "--quality", "0.9:0.1"), ("--quality range", "inverted")),
    (("maneuvers", "query", "--mach", "fast"), ("--mach 'fast'", "LO:HI")),
    (("maneuvers", "query", "--config", "gear=maybe"), ("configuration gear 'maybe'", "up, down")),
    (("maneuvers", "query", "--config", "flap=0"), ("configuration key 'flap'", "'flaps'")),
    (("maneuvers", "query", "--aircraft", "nosuch"), ("unknown aircraft 'nosuch'", "ac-a")),
    (("maneuvers", "query", "--aircraft", "ac_a"), ("did you mean 'ac-a'?",)),
    (("maneuvers", "query", "--flight", "S9"), ("no flight 'S9'",)),
    (("maneuvers", "query", "--record", "999"), ("no record 999",)),
    (("maneuvers", "query", "--limit", "0"), ("--limit 0: must be at least 1",)),
    (("maneuvers", "label", "1", "--type", "dutchroll"), ("did you mean 'dutch_roll'?",)),
    (("maneuvers", "label", "1", "--start", "50", "--end", "10"), ("not after start",)),
    (("runs", "list", "--status", "bogus"), ("unknown --status 'bogus'", "done")),
    (("runs", "list", "--kind", "polars"), ("did you mean 'polar'?",)),
    (("runs", "list", "--limit", "0"), ("--limit 0",)),
    (("records", "delete", "999", "--yes"), ("no record 999",)),
    (("records", "list", "--flight", "999"), ("no flight 999",)),
    (("records", "set", "1"), ("give --aircraft, --flight or --configuration",)),
    (("records", "set", "1", "--configuration", "landng"), ("did you mean 'landing'?",)),
    (("flights", "delete", "999", "--yes"), ("no flight 999",)),
    (("flights", "list", "--aircraft", "nosuch"), ("unknown aircraft 'nosuch'",)),
    (("testpoints", "coverage", "nosuch"), ("no campaign 'nosuch'",)),
    (("testpoints", "import", "c", "matrix.csv", "-a", "nosuch"), ("unknown aircraft",)),
    (("testpoints", "import", "c", "bad_gear.csv"), ("bad_gear.csv", "unknown gear 'maybe'")),
    (("testpoints", "import", "c", "bad_type.csv"), ("did you mean 'short_period'?",)),
]
MATRICES = {
    "matrix.csv": "name,maneuver_type,altitude,mach\nA,short_period,3000,0.4\n",
    "bad_gear.csv": "name,maneuver_type,altitude,mach,config.gear\nA,short_period,3000,0.4,maybe\n",
    "bad_type.csv": "name,maneuver_type,altitude,mach\nA,shortperiod,3000,0.4\n",
}

GOOD_AIRCRAFT = """name = "new-ac"
[geometry]
s = 16.2
b = 10.9
cbar = 1.49
[[configurations]]
name = "clean"
mass = 1100.0
"""
# (file text, fragments)
BAD_AIRCRAFT = [
    (GOOD_AIRCRAFT + "wingspan = 3\n", ("unknown key 'wingspan'",)),
    (GOOD_AIRCRAFT.replace("cbar", "chord"), ("[geometry]", "unknown key 'chord'")),
    (GOOD_AIRCRAFT.replace("1100.0", '"1100 kg"'), ("(clean)", "mass", "'1100 kg'")),
    (GOOD_AIRCRAFT + 'gear = "maybe"\n', ("(clean)", "gear")),
    (GOOD_AIRCRAFT + "masss = 3.0\n", ("(clean)", "did you mean 'mass'?")),
    (GOOD_AIRCRAFT.replace("s = 16.2", "s = -1.0"), ("[geometry] s", "positive")),
]


def _state(catalog: Catalog) -> dict:
    """Row counts of the ingest tables, the store's files, audit entries, run inputs,
    campaigns and configurations."""
    snap = snapshot(catalog)
    with catalog.session() as s:
        for m in (AuditEntry, RunInput, Campaign, Configuration):
            snap["counts"][m.__tablename__] = s.scalar(select(func.count()).select_from(m))
    return snap


@pytest.fixture
def filled(catalog: Catalog) -> Catalog:
    fill(catalog, n_maneuvers=30)
    return catalog


def _one_line_usage_error(code: int, out: str, err: str, fragments: tuple[str, ...]) -> None:
    assert code == 2, (code, err)
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "Error:" not in err and "Traceback" not in err, err  # no exception class names
    for frag in fragments:
        assert frag in err, (frag, err)


def test_bad_requests_fail_in_one_line_and_change_nothing(filled: Catalog, capsys) -> None:
    for name, text in MATRICES.items():  # test matrices, in the working folder
        Path(name).write_text(text, encoding="utf-8")
    before = _state(filled)
    for argv, fragments in CASES:
        code, out, err = run_cli(capsys, *argv)
        _one_line_usage_error(code, out, err, fragments)
        assert _state(filled) == before, argv


def test_bad_aircraft_files_name_file_and_key(filled: Catalog, capsys, tmp_path: Path) -> None:
    before = _state(filled)
    for i, (text, fragments) in enumerate(BAD_AIRCRAFT):
        path = tmp_path / f"bad{i}.toml"
        path.write_text(text, encoding="utf-8")
        code, out, err = run_cli(capsys, "aircraft", "add", str(path))
        _one_line_usage_error(code, out, err, (f"bad{i}.toml", *fragments))
        assert _state(filled) == before, text
    good = tmp_path / "good.toml"
    good.write_text(GOOD_AIRCRAFT + "gear = true\n", encoding="utf-8")
    code, _, err = run_cli(capsys, "aircraft", "add", str(good))
    assert code == 0, err
    with filled.session() as s:  # a boolean gear is stored as its word
        ac = filled.aircraft(s, "new-ac")
        assert [c.gear for c in ac.configurations] == ["down"]


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ('usr = "me"\n', ("unknown key 'usr'", "did you mean 'user'?")),
        ("user = 5\n", ("user = 5", "must be a non-empty string")),
        ("url = \n", ("not valid TOML",)),
    ],
)
def test_bad_config_file(filled: Catalog, capsys, tmp_path, monkeypatch, text, fragments) -> None:
    before = _state(filled)
    cfg = tmp_path / "ftdb.toml"
    cfg.write_text(text, encoding="utf-8")
    monkeypatch.setenv("FTDB_CONFIG", str(cfg))
    code, out, err = run_cli(capsys, "maneuvers", "query")
    _one_line_usage_error(code, out, err, ("ftdb.toml", *fragments))
    monkeypatch.delenv("FTDB_CONFIG")
    assert _state(filled) == before


def test_database_errors_become_one_line() -> None:
    from sqlalchemy import exc

    from app.cli.common import error_line

    fk = exc.IntegrityError("DELETE FROM maneuvers", {}, sqlite3.IntegrityError("FOREIGN KEY"))
    msg, code = error_line(fk)
    assert code == 1 and "\n" not in msg and "IntegrityError" not in msg
    assert "FOREIGN KEY" in msg and "depends on it" in msg
    bad = exc.StatementError("bad value", "INSERT", {}, ValueError("could not convert 'x'"))
    msg, code = error_line(bad)
    assert code == 1 and "StatementError" not in msg and "could not store a value" in msg
