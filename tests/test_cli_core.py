"""The `ftdb` command: init, db, config, aircraft, flights, records, store; errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from app.cli import app
from ftdb.catalog import Catalog
from tests.cli_run import run_cli

REPO = Path(__file__).resolve().parents[1]

AIRCRAFT_TOML = """
name = "test-ac"
type = "light single-engine airplane"
registration = "D-ETST"
hq_class = "I"
[geometry]
s = 16.2
b = 10.9
cbar = 1.49
[sign_convention]
elevator = "te_down_positive"
[[configurations]]
name = "clean"
flaps_deg = 0.0
gear = "down"
mass = 1000.0
cg_mac = 0.25
ix = 1285.0
iy = 1825.0
iz = 2667.0
ixz = 0.0
"""


run = run_cli


def test_init_check_and_aircraft(settings_env: str, tmp_path: Path, capsys) -> None:
    assert run(capsys, "init")[0] == 0
    code, out, _ = run(capsys, "db", "check")
    assert code == 0 and "in sync" in out
    f = tmp_path / "ac.toml"
    f.write_text(AIRCRAFT_TOML)
    assert run(capsys, "aircraft", "add", str(f))[0] == 0
    code, out, _ = run(capsys, "aircraft", "list", "--json")
    rows = json.loads(out)
    assert code == 0 and rows[0]["name"] == "test-ac" and rows[0]["configurations"] == ["clean"]
    code, out, _ = run(capsys, "aircraft", "show", "test-ac", "--json")
    data = json.loads(out)
    assert data["configurations"][0]["iy"] == 1825.0
    code, _, err = run(capsys, "aircraft", "add", str(f))
    assert code == 1 and err.count("\n") == 1 and "exists" in err
    assert run(capsys, "aircraft", "add", "--replace", str(f))[0] == 0
    code, out, _ = run(capsys, "flights", "list", "--json")
    assert code == 0 and json.loads(out) == []
    code, out, _ = run(capsys, "records", "list", "--json")
    assert code == 0 and json.loads(out) == []


def test_errors_are_one_line_without_traceback(settings_env: str, tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, "aircraft", "list")
    assert code == 1 and "ftdb init" in err and "Traceback" not in err
    run(capsys, "init")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[geometry]\ns = 1\n")
    code, _, err = run(capsys, "aircraft", "add", str(bad))
    assert code == 1 and err.strip().count("\n") == 0
    assert "bad.toml" in err and "geometry.b" in err
    code, _, err = run(capsys, "records", "show", "99")
    assert code == 1 and "no record 99" in err


def test_debug_shows_traceback(settings_env: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", "from app.cli import main; main()", "--debug", "aircraft", "list"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert proc.returncode != 0 and "Traceback" in proc.stderr


def test_config_show_reports_sources(settings_env: str, capsys) -> None:
    code, out, _ = run(capsys, "config", "show", "--json")
    data = json.loads(out)
    assert code == 0 and data["url"] == settings_env and data["source.url"] == "env FTDB_URL"


def test_config_file_is_read(tmp_path: Path, monkeypatch) -> None:
    from ftdb.settings import load_settings

    monkeypatch.delenv("FTDB_URL", raising=False)
    monkeypatch.delenv("FTDB_DATA", raising=False)
    cfg = tmp_path / "ftdb.toml"
    cfg.write_text('url = "sqlite:///x.db"\ndata = "s3://bucket/ftdb"\n')
    monkeypatch.setenv("FTDB_CONFIG", str(cfg))
    s = load_settings()
    assert s.url == "sqlite:///x.db" and s.data == "s3://bucket/ftdb"
    monkeypatch.setenv("FTDB_URL", "sqlite:///y.db")
    assert load_settings().url == "sqlite:///y.db"


def test_defaults_are_local_sqlite(tmp_path: Path, monkeypatch) -> None:
    from ftdb.settings import load_settings

    for var in ("FTDB_URL", "FTDB_DATA", "FTDB_CONFIG"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.chdir(tmp_path)
    s = load_settings()
    assert s.url == "sqlite:///ftdb-data/catalog.db" and s.data == "ftdb-data/store"


def test_store_gc_command(catalog: Catalog, capsys) -> None:
    import numpy as np

    from ftdb.store import make_table

    catalog.store.write(make_table(np.arange(3), {"a": np.zeros(3)}))
    code, out, _ = run(capsys, "store", "gc")
    assert code == 0 and "removed 1 orphan" in out


def test_every_command_has_help() -> None:
    import typer.main

    from app.cli.common import is_option, iter_commands

    seen = 0
    for path, cmd in iter_commands(typer.main.get_command(app)):
        seen += 1
        text = (cmd.help or cmd.short_help or "").strip()
        assert text, f"`ftdb {' '.join(path)}` has no help text"
        for p in cmd.params:
            if is_option(p) and p.name != "help":
                assert p.help, f"`ftdb {' '.join(path)}` option {p.opts} has no help"
    assert seen > 20  # the walk reaches the subcommands
