"""A fast, self-explaining CLI: help and usage errors before the heavy imports, choices known
up front that agree with the jobs, help without Python metavars, iterations shown on a
terminal, `runs show` printing what --json has."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli_run import run_cli

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "pandas", "sqlalchemy", "pyarrow", "scipy", "pint", "pydantic")


def test_help_and_usage_errors_load_no_heavy_library(tmp_path: Path) -> None:
    """`ftdb --help`, `-h` of a command and the usage errors are answered from the argument
    values alone: none of numpy, pandas, SQLAlchemy, pyarrow, scipy, pint, pydantic loads."""
    calls = [
        (["--help"], 0, "Commands:"),
        (["analyze", "derivatives", "-h"], 0, "--max-iter INTEGER"),
        (["analyze", "derivatives", "-m", "1", "--model", "bogus"], 2, "--model must be one of"),
        (["analyze", "derivatives", "-m", "1", "--method", "xx"], 2, "--method must be one of"),
        (["analyze", "derivatives", "-m", "1", "--model", "no.toml"], 2, "no such model file"),
        (["analyze", "derivatives", "-m", "1", "--max-iter", "0"], 2, "--max-iter must be at"),
        (["analyze", "polar", "-m", "1", "--bands", "x"], 2, "--bands 'x': use a width"),
        (["design", "3211", "-A", "0.1", "--omega-n", "3", "--axis", "bogus"], 2, "not an axis"),
        (["design", "sweep", "-A", "0.1", "--duration", "5", "--band", "1"], 1, "--band expects"),
        (["aircraft", "add", str(tmp_path / "none.toml")], 2, "none.toml: no such file"),
        (["testpoints", "import", "c", str(tmp_path / "m.csv")], 2, "m.csv: no such file"),
        (["--units", "imperial", "flights", "list"], 2, "--units 'imperial'"),
        (["flights", "list", "--bogus"], 2, "No such option"),
    ]
    code = (
        "import contextlib, io, json, sys\n"
        "from app.cli import main\n"
        f"calls = {calls!r}\n"
        "for args, want, text in calls:\n"
        "    out, err = io.StringIO(), io.StringIO()\n"
        "    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):\n"
        "        try:\n"
        "            main(args)\n"
        "            rc = 0\n"
        "        except SystemExit as exc:\n"
        "            rc = exc.code or 0\n"
        "    assert rc == want and text in out.getvalue() + err.getvalue(), (args, rc, "
        "out.getvalue()[-300:], err.getvalue())\n"
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))\n"
    )
    env = {"PATH": "/usr/bin:/bin", "FTDB_URL": f"sqlite:///{tmp_path}/none.db",
           "FTDB_DATA": str(tmp_path / "store"), "HOME": str(tmp_path)}  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1]) == []


def test_listings_load_neither_pandas_nor_the_store(tmp_path: Path) -> None:
    """`ftdb flights list` and `ftdb runs list` query the catalog and print a table: the
    store's libraries (pyarrow, fsspec) and pandas stay unloaded, also with ftdb.query and
    ftdb.runs imported."""
    from ftdb.catalog import Catalog

    url = f"sqlite:///{(tmp_path / 'catalog.db').as_posix()}"
    Catalog.open(url=url, data=(tmp_path / "store").as_posix()).init()
    code = (
        "import json, sys\n"
        "from app.cli import main\n"
        "for args in (['flights', 'list'], ['runs', 'list', '--json']):\n"
        "    try:\n"
        "        main(args)\n"
        "    except SystemExit as exc:\n"
        "        assert not exc.code, (args, exc.code)\n"
        "import ftdb.query, ftdb.runs  # pandas loads with their first frame\n"
        "print(json.dumps([m for m in ('pandas', 'pyarrow', 'fsspec') if m in sys.modules]))\n"
    )
    env = {"PATH": "/usr/bin:/bin", "FTDB_URL": url, "FTDB_DATA": str(tmp_path / "store"),
           "HOME": str(tmp_path), "FTDB_USER": "tester"}  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env,
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-2] == "[]", proc.stdout  # runs list --json: no runs
    assert json.loads(proc.stdout.splitlines()[-1]) == [], proc.stdout


def test_choices_known_up_front_agree_with_the_jobs() -> None:
    from analysis.design import allowed_axes
    from analysis.estimation import available_models
    from analysis.jobs.derivatives import METHODS
    from analysis.jobs.polar import METHODS as POLAR
    from app.cli.analyze import DERIVATIVE_METHODS, POLAR_METHODS, builtin_models
    from app.cli.design import AXES

    assert tuple(METHODS) == DERIVATIVE_METHODS and tuple(POLAR) == POLAR_METHODS
    assert tuple(allowed_axes()) == AXES
    assert builtin_models() == ["lateral", "longitudinal", "short_period"]
    assert set(builtin_models()) <= set(available_models())


def test_help_shows_no_python_metavars() -> None:
    import typer.main

    from app.cli import app
    from app.cli.common import iter_commands
    from app.cli.lazy import plain_metavar

    assert plain_metavar("<list[str]>") == "TEXT" and plain_metavar("<float>") == "NUMBER"
    assert plain_metavar("<int>") == "INTEGER" and plain_metavar("<a|b>") == "[a|b]"
    assert plain_metavar("LO:HI") == "LO:HI"
    root = typer.main.get_command(app)
    seen = 0
    for path, cmd in iter_commands(root):
        ctx = cmd.make_context("ftdb " + " ".join(path), [], resilient_parsing=True)
        text = cmd.get_help(ctx)
        assert "<list[" not in text and "<str>" not in text and "<float>" not in text, path
        seen += 1
    assert seen > 40


def test_iteration_line_only_on_a_terminal() -> None:
    from app.cli.analyze import IterationLine

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Tty()
    line = IterationLine("short_period (oe)", tty)
    line(1, 1234.5)
    line(2, 987.25)
    line.close()
    text = tty.getvalue()
    assert "\rshort_period (oe): iteration 1, cost 1234.5, " in text
    assert "iteration 2, cost 987.25" in text and text.endswith("\r")
    pipe = io.StringIO()
    quiet = IterationLine("x", pipe)
    quiet(1, 1.0)
    quiet.close()
    assert not quiet.active and pipe.getvalue() == ""
    assert not IterationLine("x", Tty(), enabled=False).active  # --json


@pytest.fixture(scope="module")
def derivatives_run(tmp_path_factory):
    """A catalog with one 60-s longitudinal maneuver and a short-period output-error run."""
    from analysis.jobs.derivatives import run_derivatives
    from benchmarks.estimation_speed import build_catalog, longitudinal_case

    man, _, _ = longitudinal_case()
    cat, mid = build_catalog(tmp_path_factory.mktemp("runs-show"), man)
    res = run_derivatives(cat, [mid], model="short_period")
    yield cat, res.run_id
    cat.close()


def _show(capsys, rid: int) -> tuple[dict, str]:
    code, out, err = run_cli(capsys, "runs", "show", str(rid), "--json")
    assert code == 0, err
    code, text, err = run_cli(capsys, "runs", "show", str(rid))
    assert code == 0, err
    return json.loads(out), text


def _shows_the_common_parts(data: dict, text: str) -> None:
    for key in data["parameters"]:  # every setting
        assert f"│ {key} " in text, key
    for title in ("settings", "inputs", "estimates", "reviews"):
        assert title in text, title
    for est in data["estimates"]:
        assert f"│ {est['parameter']} " in text


def test_runs_show_prints_what_json_has(derivatives_run, monkeypatch, capsys) -> None:
    cat, rid = derivatives_run
    monkeypatch.setenv("FTDB_URL", cat.settings.url)
    monkeypatch.setenv("FTDB_DATA", cat.settings.data)
    data, text = _show(capsys, rid)
    _shows_the_common_parts(data, text)
    result = data["result"]
    for title in ("fit quality", "fit diagnostics", "modes", "correlations above", "result"):
        assert title in text, title
    assert f"│ iterations         │ {result['iterations']}" in text
    assert f"│ start_method       │ {result['start_method']}" in text
    for check in result["diagnostics"]["checks"]:
        assert f"│ {check} " in text
    for man, metrics in result["fit"].items():
        for output in metrics["tic"]:
            assert f"│ {man} │ {output} " in text.replace("  ", " ").replace("  ", " ")
    modes = [k for k, v in result["modes"].items() if isinstance(v, dict) and k != "levels"]
    assert modes and all(f"│ {m} " in text for m in modes)


def test_runs_show_of_a_polar_run(demo_catalog, monkeypatch, capsys) -> None:
    monkeypatch.setenv("FTDB_URL", demo_catalog.url)
    monkeypatch.setenv("FTDB_DATA", demo_catalog.data)
    code, out, err = run_cli(capsys, "runs", "list", "--kind", "polar", "--json")
    assert code == 0, err
    rid = next(r["id"] for r in json.loads(out) if r["status"] in ("done", "warn"))
    data, text = _show(capsys, rid)
    _shows_the_common_parts(data, text)
    assert "polar bands" in text and "rejected samples" in text
    assert f"│ rejected  │ {data['result']['rejections']['rejected']}" in text
