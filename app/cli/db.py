"""`ftdb db`: schema migrations (Alembic, imported by these commands only: about 0.1 s that
every other command, e.g. `ftdb ingest`, does not pay at start-up)."""

from __future__ import annotations

import typer

from app.cli.common import CliError, open_catalog, print_json

app = typer.Typer(help="Create, upgrade, downgrade and check the catalog schema (Alembic).")


@app.command()
def upgrade(revision: str = typer.Argument("head", help="Target revision.")) -> None:
    """Upgrade the catalog schema (default: to the newest revision)."""
    from ftdb import migrate

    cat = open_catalog(require_current=False)
    migrate.upgrade(cat.engine, revision)
    typer.echo(f"catalog at revision {migrate.current(cat.engine)}")


@app.command()
def downgrade(
    revision: str = typer.Argument("-1", help="Target revision, '-1' for one step, 'base'."),
) -> None:
    """Downgrade the catalog schema ('base' removes every table)."""
    from ftdb import migrate

    cat = open_catalog(require_current=False)
    migrate.downgrade(cat.engine, revision)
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
