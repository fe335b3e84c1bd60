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
    assert code == 2 and err.count("\n") == 1 and "exists" in err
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
    assert code == 2 and err.strip().count("\n") == 0
    assert "bad.toml" in err and "geometry.b" in err
    code, _, err = run(capsys, "records", "show", "99")
    assert code == 2 and "no record 99" in err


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
    code, out, _ = run(capsys, "store", "gc", "--grace", "0")  # the file is seconds old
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


def _command_summary(cmd) -> tuple:
    """What a Click command shows and parses: class, help, options, their help and types."""
    params = tuple(
        (
            type(p).__name__,
            p.name,
            tuple(p.opts),
            getattr(p, "help", None),
            repr(p.default),
            p.required,
            p.multiple,
            p.nargs,
            str(getattr(p, "type_descriptor", None) and p.type_descriptor.annotation),
        )
        for p in cmd.params
    )
    subs = tuple(getattr(cmd, "commands", {}))
    settings = tuple(
        repr(getattr(cmd, a, None))
        for a in (
            "rich_markup_mode",
            "suggest_commands",
            "context_settings",
            "no_args_is_help",
            "invoke_without_command",
            "epilog",
        )
    )
    return (type(cmd).__name__, cmd.name, cmd.help, cmd.short_help, cmd.hidden, params, subs,
            settings)  # fmt: skip


def test_command_table_says_which_modules_are_groups() -> None:
    import importlib

    from app.cli import SUBCOMMANDS

    listed = {module for module, _, _ in SUBCOMMANDS}
    for module, _name, is_group in SUBCOMMANDS:
        mod = importlib.import_module(f"app.cli.{module}")
        assert hasattr(mod, "app") == is_group, module
        assert hasattr(mod, "app") or hasattr(mod, "command"), module
    helpers = {"__init__", "common", "lazy", "coercion", "run_view"}
    on_disk = {p.stem for p in (REPO / "app" / "cli").glob("*.py")} - helpers
    assert on_disk == listed, on_disk ^ listed


def test_lazy_root_builds_the_commands_add_typer_builds() -> None:
    """The lazily built tree equals the one of a root that imports every module and
    registers it with add_typer/command (the CLI before lazy loading)."""
    import importlib

    import typer
    import typer.main

    from app.cli import SUBCOMMANDS, config_app, init
    from app.cli.common import iter_commands

    eager = typer.Typer(
        name="ftdb",
        help=app.info.help,
        no_args_is_help=True,
        pretty_exceptions_enable=False,
        add_completion=False,
        rich_markup_mode=None,
        context_settings=app.info.context_settings,
    )
    eager.callback()(app.registered_callback.callback)
    eager.command()(init)
    eager.add_typer(config_app, name="config")
    for module, name, _ in SUBCOMMANDS:
        mod = importlib.import_module(f"app.cli.{module}")
        if hasattr(mod, "app"):
            eager.add_typer(mod.app, name=name)
        else:
            eager.command(name)(mod.command)
    want = [(p, _command_summary(c)) for p, c in iter_commands(typer.main.get_command(eager))]
    got = [(p, _command_summary(c)) for p, c in iter_commands(typer.main.get_command(app))]
    assert [p for p, _ in got] == [p for p, _ in want]
    for (path, g), (_, w) in zip(got, want, strict=True):
        if not path:  # the root: a LazyGroup instead of a TyperGroup, all else equal
            g, w = g[1:], w[1:]
        assert g == w, path


def test_root_group_builds_a_command_only_when_asked() -> None:
    import typer.main

    root = typer.main.get_command(app)
    names = list(root.commands)
    # single commands (the root's own first) before the groups (config first)
    assert names[0] == "init" and {"demo", "app", "ingest"} <= set(names)
    assert names.index("demo") < names.index("app") < names.index("config") < names.index("db")
    assert not any(root.commands.is_loaded(n) for n in names if n not in ("init", "config"))
    assert root.get_command(None, "ingest").name == "ingest"
    assert [n for n in names if root.commands.is_loaded(n)] == ["init", "config", "ingest"]
    assert root.get_command(None, "no-such") is None


def _coerced(runtime, value):
    """(result, type) or ('error', message) of converting one value."""
    from typer import BadParameter

    try:
        out = runtime._coerce_value(value, param=None, ctx=None)
    except BadParameter as exc:
        return ("error", exc.message)
    return (out, type(out).__name__)


def test_fast_conversion_equals_typers(tmp_path: Path) -> None:
    from typer._coercion import resolve_type_descriptor
    from typer.models import ArgumentInfo, OptionInfo

    from app.cli import coercion

    there = tmp_path / "f.csv"
    there.write_text("x")
    missing = str(tmp_path / "sub" / "." / "no.csv")
    cases = [
        (str, OptionInfo(), ["abc", "", " a b ", "ä", b"bytes"]),
        (bool, OptionInfo(), [True, False]),
        (Path, OptionInfo(), ["a/./b/", "", "-", str(there), missing, b"x"]),
        (Path, OptionInfo(exists=True), [str(there), missing]),
        (Path, OptionInfo(exists=True, dir_okay=False), [str(tmp_path)]),
        (Path, OptionInfo(exists=True, file_okay=False), [str(there)]),
        (list[Path], ArgumentInfo(), [("a", "b/./c"), [str(there)], ()]),
        (list[Path], ArgumentInfo(exists=True), [(str(there), missing)]),
        (list[str], OptionInfo(), [("k=v", ""), [], ("a", b"b")]),
        (int, OptionInfo(), ["3", "-12", "+4", " 3", "3.0", "1_000", "x", "", 5, True, 2.0]),
        (float, OptionInfo(), ["1", "1.5", "-1.5e-3", ".5", "5.", "inf", "1e", "x", 3, 2.5, " 1"]),
        (list[int], OptionInfo(), [("1", "2"), ("1", "a"), []]),
        (list[float], ArgumentInfo(), [("1.5", "2"), ("1", "x")]),
    ]
    for annotation, info, values in cases:
        desc = resolve_type_descriptor(annotation, info)
        fast = coercion.fast_param(desc)
        assert fast is not None, annotation
        typer_own = fast.adapter_param()
        for value in values:
            assert _coerced(fast, value) == _coerced(typer_own, value), (annotation, value)
    for annotation in (tuple[int, int], dict):  # not on the fast path: Typer's adapter
        assert coercion.fast_param(resolve_type_descriptor(annotation, OptionInfo())) is None


def test_options_left_unset_build_no_pydantic_adapter() -> None:
    """An int/float option given a plain number, and an option of another type left at its
    None default, convert without pydantic (its import and adapters cost ~0.1 s per run)."""
    code = (
        "import sys\n"
        "from app.cli import main\n"
        "try:\n"
        "    main(['analyze', 'derivatives', '-m', '1', '--max-iter', '5', '--tol', '1e-3',\n"
        "          '--method', 'nope'])\n"
        "except SystemExit as exc:\n"
        "    assert exc.code == 2, exc.code\n"
        "assert 'pydantic' not in sys.modules\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "--method must be one of oe" in proc.stderr


def test_cli_values_reach_the_command_unchanged(settings_env: str, tmp_path: Path, capsys):
    """`--config`, `--profile` and the paths of `ftdb ingest` arrive as Typer would pass
    them: a missing path is reported by the command, a bad --config pair too."""
    code, _, err = run(capsys, "ingest", str(tmp_path / "nothing.csv"))
    assert code == 1 and "nothing.csv: no such file or folder" in err
    f = tmp_path / "a.csv"
    f.write_text("t\n1\n")
    code, _, err = run(capsys, "ingest", str(f), "-c", "novalue")
    assert code == 2 and "--config expects KEY=VALUE, got 'novalue'" in err


def test_cli_runs_without_typers_internal_coercion_modules(tmp_path: Path) -> None:
    """The fast conversion imports Typer's private ``_coercion``/``_param_types`` (Typer 0.2x);
    where that import fails (an older Typer: the pin allows >= 0.12) the CLI still starts and
    converts arguments with Typer's own code (a str and a Path argument here)."""
    prof = tmp_path / "p.toml"
    prof.write_text('name = "p"\nversion = "1"\n[channels]\nQ = "q"\n')
    csv = tmp_path / "f.csv"
    csv.write_text("time,Q\ns,rad/s\n0,0.1\n0.01,0.2\n")
    code = (
        "import sys\n"
        "sys.modules['app.cli.coercion'] = None\n"  # its import fails, as on an older Typer
        "import app.cli as cli\n"
        "assert cli.coercion is None\n"
        "cli.main(sys.argv[1:])\n"
    )
    proc = subprocess.run([sys.executable, "-c", code, "profiles", "check", str(prof), str(csv)],
                          cwd=REPO, capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Q" in proc.stdout and "q" in proc.stdout
