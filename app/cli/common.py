"""Shared CLI helpers: the catalog from settings, `--json` beside rich tables, one-line errors."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Sequence
from datetime import date, datetime
from typing import TYPE_CHECKING, Any

import typer

if TYPE_CHECKING:
    from ftdb.catalog import Catalog

JSON_OPTION = typer.Option(False, "--json", help="Print machine-readable JSON on stdout.")


class CliError(Exception):
    """An error the CLI shows as one line on stderr with a non-zero exit."""


class UsageError(CliError):
    """A command line that cannot be right (bad option value): one line, exit code 2."""


USAGE_EXIT = 2
# Exceptions of these packages carry a message for people: shown without their class name.
_PACKAGES = ("ftdb", "ingest", "analysis", "app")


def error_line(exc: BaseException) -> tuple[str, int]:
    """The one line (without 'error: ') and exit code the CLI shows for an exception.

    Requests that cannot be right (ftdb.catalog.RequestError, ftdb.settings.SettingsError,
    UsageError) exit 2; other failures exit 1. The project's own exceptions show their
    message alone; any other keeps its class name (a bug). Database errors are translated
    into what the catalog refused and what to do, instead of the driver's text.
    """
    usage = (UsageError, *_loaded("ftdb.catalog", "RequestError"),
             *_loaded("ftdb.settings", "SettingsError"))  # fmt: skip
    code = USAGE_EXIT if isinstance(exc, usage) else 1
    own = type(exc).__module__.split(".")[0] in _PACKAGES  # IngestError, ReaderError, ...
    if isinstance(exc, (CliError, *_loaded("ftdb.catalog", "CatalogError"))) or own:
        return _redacted(_first_line(exc)), code
    db = _database_error(exc)
    if db is not None:
        return _redacted(db), 1
    return _redacted(f"{type(exc).__name__}: {_first_line(exc)}"), 1


def _redacted(line: str) -> str:
    """The line with URL passwords and the configured catalog's and store's passwords hidden
    (``ftdb.settings.redact``)."""
    import os

    from ftdb.settings import redact

    urls = [os.environ.get("FTDB_URL"), os.environ.get("FTDB_DATA")]
    urls += [u for c in _OPENED for u in (c.settings.url, c.settings.data)]
    return redact(line, *urls)


def _loaded(module: str, name: str) -> tuple[type, ...]:
    """(the class) when ``module`` is imported already, else (): an exception of a module
    that was never imported cannot have been raised, and a usage error stays fast."""
    mod = sys.modules.get(module)
    return (getattr(mod, name),) if mod is not None else ()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _database_error(exc: BaseException) -> str | None:
    """One line for a SQLAlchemy error (None for any other exception)."""
    if "sqlalchemy" not in sys.modules:
        return None
    from sqlalchemy import exc as sa

    if not isinstance(exc, sa.SQLAlchemyError):
        return None
    orig = getattr(exc, "orig", None)
    detail = _first_line(orig) if orig is not None else _first_line(exc)
    detail = detail.split("[SQL:")[0].strip()
    if isinstance(exc, sa.IntegrityError):
        return (
            f"the catalog refused the change ({detail}); another row depends on it or it "
            "exists already (run with --debug for the statement)"
        )
    if isinstance(exc, sa.OperationalError) and "database is locked" in detail:
        from ftdb.races import LOCKED_ADVICE

        return LOCKED_ADVICE
    if isinstance(exc, sa.OperationalError):
        return f"the catalog database is not reachable or failed ({detail})"
    if isinstance(exc, sa.StatementError):  # DataError and binding errors
        return (
            f"the catalog could not store a value ({detail}); check the types in the input "
            "(run with --debug for the statement)"
        )
    return f"catalog error ({detail})"


_OPENED: list[Catalog] = []


def open_catalog(*, require_current: bool = True) -> Catalog:
    """The catalog of the current settings; by default it must be at the schema head.

    It is closed when the command ends (``close_catalogs``, called by ``app.cli.main``).
    """
    from ftdb.catalog import Catalog

    cat = Catalog.open()
    _OPENED.append(cat)
    if require_current:
        cat.require_current()
    return cat


def close_catalogs() -> None:
    """Close (dispose the engines of) the catalogs the command opened: the database
    connections close here, not when the interpreter tears the objects down at exit."""
    while _OPENED:
        _OPENED.pop().close()


def _default(obj: Any) -> Any:
    if isinstance(obj, datetime | date):
        return obj.isoformat()
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return str(obj)


def print_json(data: Any) -> None:
    """Write data as JSON to stdout: SI, floats without binary noise (``13.92``); with an
    explicit ``--units`` other than si, converted fields renamed with their unit
    (``altitude_ft``; app.display.units)."""
    from app.display.units import exact_data, json_display

    shown = json_display()
    if shown is not None and isinstance(data, dict):
        data = shown.record(data)
    elif shown is not None and isinstance(data, list):
        data = [shown.record(r) if isinstance(r, dict) else r for r in data]
    data = exact_data(json.loads(json.dumps(data, default=_default)))
    sys.stdout.write(json.dumps(data, indent=2) + "\n")


def print_table(
    rows: Sequence[dict[str, Any]], columns: Iterable[str] | None = None, title: str | None = None
) -> None:
    """A rich table of rows (dicts) on stdout in the display units (app.display.units): unit
    labels in the headers, values rounded to their field's resolution."""
    from rich.console import Console
    from rich.table import Table

    rows = list(rows)
    cols = list(columns) if columns is not None else (list(rows[0]) if rows else [])
    from rich.markup import escape

    from app.display.units import current

    shown = current()
    table = Table(title=escape(title) if title else None, show_lines=False)
    for c in cols:
        table.add_column(escape(shown.header(c)))
    for row in rows:  # escaped: '[ft]' and user text are not rich markup
        table.add_row(*(escape(shown.cell(c, row.get(c), row)) for c in cols))
    # A terminal sets its own width; a pipe or file gets wide rows instead of wrapped cells.
    console = Console(width=None if sys.stdout.isatty() else 200)
    if not rows:
        console.print(f"[dim]{title or 'result'}: nothing to show[/dim]")
        return
    console.print(table)


def emit(
    rows: Sequence[dict[str, Any]],
    as_json: bool,
    columns: Iterable[str] | None = None,
    title: str | None = None,
) -> None:
    """JSON (every field) or a table (the chosen columns)."""
    if as_json:
        print_json(list(rows))
    else:
        print_table(rows, columns, title)


def write_csv(frame: Any) -> None:
    """A DataFrame as CSV on stdout in the display units: headers with their unit
    (``altitude [m]``), values at full precision without float noise (``13.92``)."""
    from app.display.units import current

    shown = current()
    out = frame.copy()
    for c in out.columns:
        if out[c].dtype.kind in "fiu":
            out[c] = [shown.exact(c, v) for v in out[c]]
    out.columns = shown.csv_columns(out.columns)
    out.to_csv(sys.stdout, index=False)


def emit_mapping(data: dict[str, Any], as_json: bool, title: str | None = None) -> None:
    """One object: JSON, or a two-column table of its scalar fields (and lists of scalars)."""
    if as_json:
        print_json(data)
        return
    from app.display.units import current

    shown = current()
    rows = [
        {"field": shown.header(k), "value": shown.cell(k, v, data)}
        for k, v in data.items()
        if not isinstance(v, dict)
        and not (isinstance(v, list | tuple) and any(isinstance(x, dict | list) for x in v))
    ]
    print_table(rows, ["field", "value"], title)


def require_files(paths: Iterable[Any], *, folders: bool = False) -> None:
    """Refuse (UsageError) a path that is not an existing file (or, with ``folders``, folder)
    before any heavy import: ``error: PATH: no such file``."""
    from pathlib import Path

    for p in paths:
        path = Path(p)
        if path.is_dir() and not folders:
            raise UsageError(f"{path}: is a folder, not a file")
        if not path.exists():
            raise UsageError(f"{path}: no such file" + (" or folder" if folders else ""))


def parse_key_values(items: Sequence[str] | None, what: str = "--config") -> dict[str, str]:
    """Parse KEY=VALUE options into a dict; a malformed one is a UsageError."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"{what} expects KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def split_names(text: str | None) -> list[str] | None:
    """'a,b c' -> ['a', 'b', 'c']; None stays None (the option was not given)."""
    return None if text is None else [t for t in text.replace(",", " ").split() if t]


def parse_fixed_values(text: str | None, example: str) -> dict[str, float]:
    """'NAME=VALUE,...' of a ``--fix`` option -> {name: value}; a malformed term is a CliError
    showing ``example`` (a UsageError)."""
    out: dict[str, float] = {}
    for term in split_names(text) or []:
        key, sep, value = term.partition("=")
        try:
            out[key] = float(value)
        except ValueError:
            sep = ""
        if not sep or not key:
            raise UsageError(f"--fix {term!r}: use NAME=VALUE (e.g. {example})")
    return out


def confirm(question: str, yes: bool) -> None:
    """Go on when ``yes`` or the person answers yes; a closed or non-terminal stdin without
    ``--yes`` is a UsageError (nothing is changed)."""
    if yes:
        return
    if not sys.stdin or not sys.stdin.isatty():
        raise UsageError(f"{question}: not confirmed (stdin is not a terminal); add --yes")
    if not typer.confirm(question + "?", default=False):
        raise typer.Abort()


YES_OPTION = typer.Option(False, "--yes", "-y", help="Do it without asking.")
ORPHAN_RUNS_OPTION = typer.Option(
    False,
    "--orphan-runs",
    help="Delete even maneuvers analysis runs used: the runs stay, their inputs keep the data "
    "hash and a note of what was deleted, by whom and when.",
)


def iter_commands(cmd: Any, path: list[str] | None = None):
    """Yield (path, command) for a Click/Typer command and all its subcommands, depth first."""
    path = path or []
    yield path, cmd
    for name, sub in getattr(cmd, "commands", {}).items():
        yield from iter_commands(sub, [*path, name])


def is_option(param: Any) -> bool:
    """True for a command-line option (not an argument)."""
    return getattr(param, "param_type_name", "") == "option"
