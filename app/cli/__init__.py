"""The `ftdb` command: a thin Typer layer over the Python APIs.

Command groups live one per module in this package. A module exposes either ``app`` (a Typer
group) or ``command`` (a single command) and is listed in ``SUBCOMMANDS``. A module is
imported only when its command runs or help lists it (``app.cli.lazy``): `ftdb ingest` loads
``app.cli.ingest`` and no other command module. Each must still import heavy libraries inside
its commands, not at module level (`ftdb --help` imports them all).
"""

from __future__ import annotations

import atexit
import gc
import sys
from typing import Any

# No collections while the imports below (Typer, SQLAlchemy, numpy, pyarrow, the models)
# build their ~90,000 long-lived objects, and those objects then moved to the permanent
# generation: the collector would walk them again and again and find nothing to free
# (~0.04 s CPU of every `ftdb` process; pausing without the freeze only postpones the walks).
# Once per process, on the first import: an in-process caller keeps for good the objects
# alive at that moment (modules and classes, which it keeps anyway).
_GC_WAS_ENABLED = gc.isenabled()
gc.disable()
try:
    import typer

    try:  # the fast path needs Typer's internal coercion modules (Typer >= 0.2x)
        from app.cli import coercion
    except ImportError:  # an older Typer (the pin allows >= 0.12): its own conversion
        coercion = None  # type: ignore[assignment]
    from app.cli.common import UsageError, close_catalogs, emit_mapping, open_catalog
    from app.cli.lazy import lazy_group, plain_metavars
finally:
    gc.freeze()
    if _GC_WAS_ENABLED:
        gc.enable()

if coercion is not None:
    coercion.install()  # str and Path values without pydantic (same results as Typer's)
plain_metavars()  # `--type TEXT`, not `--type <list[str]>`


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

# (module, command name, is a group): imported when the command is looked up. `ftdb --help`
# lists the single commands (init, then these in this order) before the groups (config, then
# these); is_group must say whether the module has ``app`` (tests/test_cli_core.py checks).
SUBCOMMANDS: tuple[tuple[str, str, bool], ...] = (
    ("db", "db", True),
    ("aircraft", "aircraft", True),
    ("flights", "flights", True),
    ("records", "records", True),
    ("ingest", "ingest", True),
    ("profiles", "profiles", True),
    ("maneuvers", "maneuvers", True),
    ("testpoints", "testpoints", True),
    ("analyze", "analyze", True),
    ("runs", "runs", True),
    ("design", "design", True),
    ("aero", "aero", True),
    ("report", "report", True),
    ("store", "store", True),
    ("users", "users", True),
    ("backup", "backup", False),
    ("restore", "restore", False),
    ("demo", "demo", False),
    ("dashboard", "app", False),
)

app = typer.Typer(
    name="ftdb",
    help="ftdb: flight-test database and maneuver management.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode=None,
    cls=lazy_group("app.cli", SUBCOMMANDS, lambda: app),
    context_settings={"help_option_names": ["-h", "--help"]},  # inherited by every command
)


def _print_version(value: bool) -> None:
    if value:
        from ftdb import __version__

        typer.echo(f"ftdb {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks on errors."),
    version: bool = typer.Option(
        False,
        "--version",
        help="Print the version and exit.",
        is_eager=True,
        callback=_print_version,
    ),
    units: str = typer.Option(
        None,
        "--units",
        metavar="SYSTEM",
        help="Units of tables and CSV: si, us (ft, kt, deg, psf, lb, lbf, slug ft^2) or "
        "ft-kt-deg (ft, kt, deg; the rest SI). Default: `units` in ftdb.toml or FTDB_UNITS, "
        "else si. JSON is SI unless --units is given (then converted keys carry the unit).",
    ),
) -> None:
    """ftdb: flight-test database and maneuver management."""
    from app.display import units as display

    display.reset()
    if units is not None:
        from ftdb.settings import UNIT_SYSTEMS

        if units not in UNIT_SYSTEMS:
            raise UsageError(f"--units {units!r}: use one of {', '.join(UNIT_SYSTEMS)}")
        display.use(units, explicit=True)


@app.command()
def init() -> None:
    """Create the catalog (or upgrade it to the newest schema) and the store folder."""
    cat = open_catalog(require_current=False)
    cat.init()
    from ftdb.settings import redacted_url

    s = cat.settings
    typer.echo(f"catalog ready: {redacted_url(s.url)}\nstore: {redacted_url(s.data)}")


config_app = typer.Typer(help="Show the settings in force.")


@config_app.command("show")
def config_show(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Show the catalog URL, store location, user and display units, and where each came
    from."""
    from ftdb.settings import load_settings, redacted_url

    s = load_settings()
    data = {
        "url": redacted_url(s.url),
        "data": redacted_url(s.data),
        "user": s.user,
        "units": s.units,
        "config_file": s.config_file,
        **{f"source.{k}": v for k, v in s.sources.items()},
    }
    emit_mapping(data, as_json, title="settings")


app.add_typer(config_app, name="config")


# Typer vendors Click; its exception base is found through a public Typer exception.
_CLICK_EXCEPTION = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


def main(argv: list[str] | None = None) -> None:
    """Entry point: one-line errors on stderr, tracebacks only with --debug.

    With ``--json`` on the command line the error line is ``{"error": "..."}`` instead (same
    exit code: 2 for a request that cannot be right, 1 for a failure), still on stderr: stdout
    keeps only the command's own JSON, parseable even when it printed a partial result.
    """
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    # Young-generation collections 70x rarer while the command runs: the heavy imports
    # (SQLAlchemy, pandas, numpy, pyarrow) build ~200,000 long-lived objects and the default
    # threshold (700) walks them over and over (~0.15 s CPU of an analysis command); cyclic
    # garbage is still collected. The thresholds are restored for in-process callers.
    thresholds = gc.get_threshold()
    gc.set_threshold(50_000, 20, 100)
    try:
        _run(args, debug, as_json="--json" in args)
    finally:
        gc.set_threshold(*thresholds)
        close_catalogs()


def _error(msg: str, as_json: bool) -> None:
    """Show one error line on stderr: ``error: MSG``, or ``{"error": MSG}`` with ``--json``."""
    if as_json:
        import json

        sys.stderr.write(json.dumps({"error": msg}) + "\n")
    else:
        sys.stderr.write(f"error: {msg}\n")


def _run(args: list[str], debug: bool, as_json: bool = False) -> None:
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
        if not as_json:
            exc.show()
        else:
            _error(_click_message(exc), True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(130)
    except Exception as exc:  # noqa: BLE001 - the CLI's last line of defence
        if debug:
            raise
        from app.cli.common import error_line

        msg, code = error_line(exc)
        _error(msg, as_json)
        sys.exit(code)


def _click_message(exc: Any) -> str:
    """A Click usage error as one line: the message and the command it is about."""
    ctx = getattr(exc, "ctx", None)
    where = f" ({ctx.command_path})" if ctx is not None else ""
    return f"{exc.format_message()}{where}"
