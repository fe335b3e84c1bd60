"""`ftdb restore`: load a backup folder into an empty catalog (and its store)."""

from __future__ import annotations

from pathlib import Path

import typer

from app.cli.common import JSON_OPTION, open_catalog, print_json


def command(
    folder: Path = typer.Argument(..., help="A folder written by `ftdb backup`."),
    force: bool = typer.Option(
        False, "--force", help="Replace the content of a catalog that is not empty (admin)."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Restore a backup into the configured catalog (same backend; it must be empty unless
    --force) and copy its store files into the store, each verified by its SHA-256; every
    table's row count is checked against the backup's manifest."""
    from ftdb import migrate
    from ftdb.backup import restore

    cat = open_catalog(require_current=False)
    summary = restore(cat, folder, force=force)
    if as_json:
        print_json(summary.as_dict())
        return
    typer.echo(
        f"restored {summary.folder}: revision {summary.revision}, {len(summary.tables)} tables, "
        f"{sum(summary.tables.values()):,} rows (as the manifest says); "
        f"{summary.store_files} store files verified"
    )
    if summary.backend == "postgresql":
        typer.echo("run `ftdb init` to re-apply the users' database grants (not in a backup)")
    if summary.revision not in migrate.heads():
        typer.echo("the backup's schema is older than this ftdb: run `ftdb init` to upgrade it")
    if summary.missing:
        typer.echo(
            f"warning: {len(summary.missing)} store file(s) were already missing when the "
            f"backup was made (first: {summary.missing[0]})"
        )
