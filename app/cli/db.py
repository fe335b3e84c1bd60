"""`ftdb db`: schema migrations (Alembic, imported by these commands only: about 0.1 s that
every other command, e.g. `ftdb ingest`, does not pay at start-up)."""

from __future__ import annotations

import typer

from app.cli.common import YES_OPTION, CliError, UsageError, confirm, open_catalog, print_json
from ftdb.settings import redacted_url

app = typer.Typer(help="Create, upgrade, downgrade and check the catalog schema (Alembic).")


@app.command()
def upgrade(revision: str = typer.Argument("head", help="Target revision.")) -> None:
    """Upgrade the catalog schema (default: to the newest revision)."""
    from ftdb import migrate

    cat = open_catalog(require_current=False)
    cat.init(revision)  # an admin's (or the first admin's, ftdb.db_roles)
    typer.echo(f"catalog at revision {migrate.current(cat.engine)}")


@app.command(context_settings={"ignore_unknown_options": True})  # `downgrade -1` is a value
def downgrade(
    revision: str = typer.Argument(
        ..., help="Target revision: -N (N steps down), a revision id (e.g. 0002) or 'base'."
    ),
    yes: bool = YES_OPTION,
) -> None:
    """Downgrade the catalog schema: shows the revisions undone and the tables and columns
    dropped with their row counts, then asks (or --yes; 'base' removes every table)."""
    from ftdb import migrate
    from ftdb.db_roles import check_can_migrate

    if revision.startswith("--"):  # unknown options arrive here (so that -1 is a value)
        raise UsageError(f"no such option: {revision} (see `ftdb db downgrade -h`)")
    cat = open_catalog(require_current=False)
    check_can_migrate(cat)  # admins only
    plan = migrate.downgrade_plan(cat.engine, revision)
    target = plan.target or "base (every table removed)"
    typer.echo(f"downgrade {redacted_url(cat.settings.url)} from {plan.current} to {target}")
    for rev, doc in plan.steps:
        typer.echo(f"  undo {rev}: {doc.splitlines()[0] if doc else ''}")
    for name, rows in plan.tables.items():
        typer.echo(f"  drop table {name} ({rows:,} rows)")
    for name, rows in plan.columns.items():
        typer.echo(f"  drop column {name} ({rows:,} values)")
    if not plan.tables and not plan.columns:
        typer.echo("  no table or column is dropped")
    what = "drop the data above" if plan.loses_data else "downgrade the schema"
    confirm(f"{what} (back it up first: `ftdb backup FOLDER`)", yes)
    migrate.downgrade(cat.engine, plan.target or "base")
    typer.echo(f"catalog at revision {migrate.current(cat.engine) or 'base (empty)'}")


@app.command()
def current(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Show the catalog's revision and the newest one the code knows."""
    from ftdb import migrate

    cat = open_catalog(require_current=False)
    info = {"current": migrate.current(cat.engine), "head": migrate.heads()}
    if as_json:
        print_json(info)
    else:
        typer.echo(f"current: {info['current'] or 'base (empty)'}; head: {', '.join(info['head'])}")


@app.command()
def check() -> None:
    """Alembic's check: do the models and the migrations agree? Exit 1 when not."""
    from ftdb import migrate

    cat = open_catalog(require_current=False)
    ok, message = migrate.check(cat.engine)
    if not ok:
        raise CliError(message)
    typer.echo(message)
