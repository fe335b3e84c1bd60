"""Imports point one way: the core loads no other part of the project and no heavy library."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("asammdf", "h5py", "pyulog", "chapter10", "streamlit", "plotly", "scipy.io")
PROJECT = ("ingest", "analysis", "app")


def _loaded_after(statement: str) -> set[str]:
    code = f"import sys, json\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
    )
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def _cli_loads(*args: str) -> set[str]:
    """Modules loaded by ``ftdb ARGS...`` run to its end in a fresh interpreter."""
    code = (
        f"from app.cli import main\ntry:\n    main({list(args)!r})\n"
        "except SystemExit as exc:\n    assert not exc.code, exc.code\n"
    )
    return _loaded_after(code)


def _top(mods: set[str]) -> set[str]:
    return {m.split(".")[0] for m in mods} | mods


def test_import_ftdb_loads_no_other_part_and_no_heavy_library() -> None:
    mods = _top(_loaded_after("import ftdb, ftdb.catalog, ftdb.store, ftdb.models, ftdb.migrate"))
    assert not (mods & set(PROJECT)), mods & set(PROJECT)
    assert not (mods & set(HEAVY)), mods & set(HEAVY)


def test_core_sources_import_nothing_outside_core() -> None:
    bad = []
    for path in (REPO / "ftdb").rglob("*.py"):
        for line in path.read_text().splitlines():
            s = line.strip()
            for part in PROJECT:
                if s.startswith((f"import {part}", f"from {part} ", f"from {part}.")):
                    bad.append(f"{path.relative_to(REPO)}: {s}")
    assert not bad, bad


def test_cli_help_loads_no_heavy_library() -> None:
    code = (
        "import sys\nsys.argv=['ftdb','--help']\nfrom app.cli import main\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
    )
    mods = _top(_loaded_after(code))
    assert not (mods & set(HEAVY)), mods & set(HEAVY)


# What `ftdb ingest` has no use for: the other command modules (imported when their command
# runs or `ftdb --help` lists them), pydantic (Typer's converter for types other than str,
# bool and Path), the UI, the analysis code and scipy's optimisers.
NOT_FOR_INGEST = (
    "app.cli.analyze",
    "app.cli.dashboard",
    "app.cli.design",
    "app.cli.records",
    "app.cli.maneuvers",
    "app.cli.db",
    "pydantic",
    "streamlit",
    "plotly",
    "analysis",
    "scipy.optimize",
    "alembic",
)


def test_ingest_loads_only_its_own_command_module(settings_env: str, tmp_path: Path) -> None:
    from tests.ingest_fixtures import write_flight

    csv, prof, _ = write_flight(tmp_path / "in", duration=5.0)
    _cli_loads("init")
    mods = _top(_cli_loads("ingest", str(csv), "--profile", str(prof), "--json"))
    assert "app.cli.ingest" in mods and "ingest.pipeline" in mods  # it did ingest
    loaded = mods & set(NOT_FOR_INGEST)
    assert not loaded, loaded
    cli_modules = {m for m in mods if m.startswith("app.cli.")}
    assert cli_modules <= {"app.cli.ingest", "app.cli.common", "app.cli.lazy", "app.cli.coercion"}


def test_command_help_loads_only_that_command_module() -> None:
    mods = _cli_loads("ingest", "--help")
    assert not {m for m in mods if m.startswith("app.cli.")} - {
        "app.cli.ingest",
        "app.cli.common",
        "app.cli.lazy",
        "app.cli.coercion",
    }
