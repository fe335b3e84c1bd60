"""A password in FTDB_URL (or FTDB_DATA) is never printed: banners, `config show`, errors, logs."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import pytest
from sqlalchemy.engine import make_url

from ftdb.settings import redact, redacted_url
from tests.cli_run import run_cli

SECRET = "Hunter2-s3cret"


@pytest.mark.parametrize(
    ("url", "shown"),
    [
        ("postgresql://user:pw@host/db", "postgresql://user:***@host/db"),
        ("postgresql+psycopg://u:p%40ss@h:5432/db", "postgresql+psycopg://u:***@h:5432/db"),
        ("postgresql://u:a@b@h/db", "postgresql://u:***@h/db"),
        ("postgresql://u@h/db?password=pw&sslmode=require", "postgresql://u@h/db?password=***&sslmode=require"),
        ("s3://KEY:SECRET@bucket/store", "s3://KEY:***@bucket/store"),
        ("sqlite:///ftdb-data/catalog.db", "sqlite:///ftdb-data/catalog.db"),
        ("postgresql://u@h/db", "postgresql://u@h/db"),
    ],
)  # fmt: skip
def test_redacted_url(url: str, shown: str) -> None:
    assert redacted_url(url) == shown


def test_redact_hides_a_known_password_anywhere() -> None:
    url = f"postgresql://bob:{SECRET}@db/x"
    text = redact(f"could not use {url}: password {SECRET} refused", url)
    assert SECRET not in text and "postgresql://bob:***@db/x" in text


def _with_password(url: str) -> str:
    return make_url(url).set(password=SECRET).render_as_string(hide_password=False)


def test_no_command_prints_the_password(
    db_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    """On PostgreSQL (trust auth ignores the password) the real catalog; on SQLite, where a
    URL has no password, an unreachable PostgreSQL catalog for the error paths."""
    on_pg = db_url.startswith("postgresql")
    url = _with_password(db_url) if on_pg else f"postgresql://ftdb:{SECRET}@127.0.0.1:1/nowhere"
    monkeypatch.setenv("FTDB_URL", url)
    monkeypatch.setenv("FTDB_DATA", (tmp_path / "store").as_posix())
    monkeypatch.setenv("FTDB_USER", "tester")
    monkeypatch.delenv("FTDB_CONFIG", raising=False)
    monkeypatch.chdir(tmp_path)
    outputs = []

    def ftdb(*args: str) -> int:
        code, out, err = run_cli(capsys, *args)
        outputs.append((args, out + err))
        return code

    assert ftdb("config", "show") == 0
    assert ftdb("config", "show", "--json") == 0
    assert ftdb("runs", "list") != 0  # empty catalog (PG) or unreachable (SQLite): an error
    if on_pg:
        assert ftdb("init") == 0
        assert ftdb("db", "downgrade", "-1") == 2  # the plan's banner, then "add --yes"
        import app.cli.dashboard as dashboard

        monkeypatch.setattr(dashboard, "serve", lambda args, env: 0)
        assert ftdb("app", "--port", "8599") == 0
        assert any("dashboard on" in text for _, text in outputs)
    else:
        assert ftdb("init") == 1
    monkeypatch.setenv("FTDB_DATA", f"s3://KEY:{SECRET}@bucket/store")
    assert ftdb("config", "show") == 0
    leaks = [args for args, text in outputs if SECRET in text]
    assert not leaks, f"password printed by: {leaks}"
    assert any("***" in text for _, text in outputs)


def test_heartbeat_log_is_redacted(caplog: pytest.LogCaptureFixture) -> None:
    from sqlalchemy import create_engine

    from ftdb.liveness import Heartbeat

    url = f"postgresql+psycopg://bob:{SECRET}@127.0.0.1:1/x"
    engine = create_engine(url)

    class Failing:
        url = engine.url

        def begin(self):
            raise RuntimeError(f"cannot reach {url} (password {SECRET})")

    with caplog.at_level(logging.WARNING, logger="ftdb.liveness"):
        beat = Heartbeat(Failing(), 1, interval=0.01).start()  # type: ignore[arg-type]
        time.sleep(0.1)
        beat.stop()
    assert "heartbeat not written" in caplog.text
    assert SECRET not in caplog.text
