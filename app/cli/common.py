"""Shared CLI helpers: the catalog from settings, `--json` beside rich tables, one-line errors."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Sequence
from datetime import date, datetime
from typing import Any

import typer

from ftdb.catalog import Catalog

JSON_OPTION = typer.Option(False, "--json", help="Print machine-readable JSON on stdout.")


class CliError(Exception):
    """An error the CLI shows as one line on stderr with a non-zero exit."""


_OPENED: list[Catalog] = []


def open_catalog(*, require_current: bool = True) -> Catalog:
    """The catalog of the current settings; by default it must be at the schema head.

    It is closed when the command ends (``close_catalogs``, called by ``app.cli.main``).
    """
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
    """Write data as JSON to stdout."""
    sys.stdout.write(json.dumps(data, default=_default, indent=2) + "\n")


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


def print_table(
    rows: Sequence[dict[str, Any]], columns: Iterable[str] | None = None, title: str | None = None
) -> None:
    """A rich table of rows (dicts) on stdout."""
    from rich.console import Console
    from rich.table import Table

    rows = list(rows)
    cols = list(columns) if columns is not None else (list(rows[0]) if rows else [])
    table = Table(title=title, show_lines=False)
    for c in cols:
        table.add_column(c)
    for row in rows:
        table.add_row(*(_fmt(row.get(c)) for c in cols))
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


def emit_mapping(data: dict[str, Any], as_json: bool, title: str | None = None) -> None:
    """One object: JSON, or a two-column table of its scalar fields."""
    if as_json:
        print_json(data)
        return
    rows = [{"field": k, "value": v} for k, v in data.items() if not isinstance(v, list | dict)]
    print_table(rows, ["field", "value"], title)


def parse_key_values(items: Sequence[str] | None, what: str = "--config") -> dict[str, str]:
    """Parse KEY=VALUE options into a dict; a malformed one is a CliError."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise CliError(f"{what} expects KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def split_names(text: str | None) -> list[str] | None:
    """'a,b c' -> ['a', 'b', 'c']; None stays None (the option was not given)."""
    return None if text is None else [t for t in text.replace(",", " ").split() if t]


def parse_fixed_values(text: str | None, example: str) -> dict[str, float]:
    """'NAME=VALUE,...' of a ``--fix`` option -> {name: value}; a malformed term is a CliError
    showing ``example``."""
    out: dict[str, float] = {}
    for term in split_names(text) or []:
        key, sep, value = term.partition("=")
        try:
            out[key] = float(value)
        except ValueError:
            sep = ""
        if not sep or not key:
            raise CliError(f"--fix {term!r}: use NAME=VALUE (e.g. {example})")
    return out


def iter_commands(cmd: Any, path: list[str] | None = None):
    """Yield (path, command) for a Click/Typer command and all its subcommands, depth first."""
    path = path or []
    yield path, cmd
    for name, sub in getattr(cmd, "commands", {}).items():
        yield from iter_commands(sub, [*path, name])


def is_option(param: Any) -> bool:
    """True for a command-line option (not an argument)."""
    return getattr(param, "param_type_name", "") == "option"
