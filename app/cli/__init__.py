"""The `ftdb` command: a thin Typer layer over the Python APIs.

Command groups live one per module in this package. A module exposes either ``app`` (a Typer
group) or ``command`` (a single command). Modules are imported when the CLI starts, so each
must import heavy libraries inside its commands, not at module level.
"""

from __future__ import annotations

import atexit
import gc
import importlib
import importlib.util
import sys

import typer

from app.cli.common import CliError, close_catalogs, emit_mapping, open_catalog


def _freeze_at_exit() -> None:
    """Move every object still alive to the GC's permanent generation when the interpreter
    exits. Finalization runs several full collections while it clears the modules; over the
    ~90,000 tracked objects of SQLAlchemy, numpy, pydantic and Typer they took 0.25-0.3 s of
    every `ftdb` command (1-hour Parquet ingest: exit 0.3 -> 0.05 s). Nothing is lost: the
    command's resources are closed before (``close_catalogs``), and the process frees its
    memory as it ends. Registered with atexit, so in-process callers (tests) are untouched.
    """
    gc.freeze()


atexit.register(_freeze_at_exit)

app = typer.Typer(
    name="ftdb",
    help="ftdb: flight-test database and maneuver management.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode=None,
)

# (module, command name): groups and commands in the order `ftdb --help` lists them.
SUBCOMMANDS: tuple[tuple[str, str], ...] = (
    ("db", "db"),
    ("aircraft", "aircraft"),
    ("flights", "flights"),
    ("records", "records"),
    ("ingest", "ingest"),
    ("profiles", "profiles"),
    ("maneuvers", "maneuvers"),
    ("testpoints", "testpoints"),
    ("analyze", "analyze"),
    ("runs", "runs"),
    ("design", "design"),
    ("store", "store"),
    ("demo", "demo"),
    ("dashboard", "app"),
)


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks on errors."),
) -> None:
    """ftdb: flight-test database and maneuver management."""


@app.command()
def init() -> None:
    """Create the catalog (or upgrade it to the newest schema) and the store folder."""
    cat = open_catalog(require_current=False)
    cat.init()
    typer.echo(f"catalog ready: {cat.settings.url}\nstore: {cat.settings.data}")


def _register() -> None:
    for module, name in SUBCOMMANDS:
        modname = f"app.cli.{module}"
        if importlib.util.find_spec(modname) is None:
            continue
        mod = importlib.import_module(modname)
        if hasattr(mod, "app"):
            app.add_typer(mod.app, name=name)
        else:
            app.command(name)(mod.command)


config_app = typer.Typer(help="Show the settings in force.")


@config_app.command("show")
def config_show(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Show the catalog URL, store location and user, and where each came from."""
    from ftdb.settings import load_settings

    s = load_settings()
    data = {
        "url": s.url,
        "data": s.data,
        "user": s.user,
        "config_file": s.config_file,
        **{f"source.{k}": v for k, v in s.sources.items()},
    }
    emit_mapping(data, as_json, title="settings")


app.add_typer(config_app, name="config")
_register()


# Typer vendors Click; its exception base is found through a public Typer exception.
_CLICK_EXCEPTION = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


def main(argv: list[str] | None = None) -> None:
    """Entry point: one-line errors on stderr, tracebacks only with --debug."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    try:
        _run(args, debug)
    finally:
        close_catalogs()


def _run(args: list[str], debug: bool) -> None:
    try:
        rc = app(args=args, prog_name="ftdb", standalone_mode=False)
        if isinstance(rc, int) and rc:  # typer.Exit(code) comes back as a return value here
            sys.exit(rc)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        sys.stderr.write("aborted\n")
        sys.exit(130)
    except _CLICK_EXCEPTION as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(130)
    except Exception as exc:  # noqa: BLE001 - the CLI's last line of defence
        if debug:
            raise
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        prefix = "" if isinstance(exc, CliError) else f"{type(exc).__name__}: "
        sys.stderr.write(f"error: {prefix}{msg}\n")
        sys.exit(1)
