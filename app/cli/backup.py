"""`ftdb backup`: copy the catalog (and its store manifest, optionally its files) to a folder."""

from __future__ import annotations

from pathlib import Path

import typer

from app.cli.common import JSON_OPTION, open_catalog, print_json


def command(
    folder: Path = typer.Argument(..., help="New (or empty) folder to write the backup to."),
    with_store: bool = typer.Option(
        False, "--with-store", help="Copy the store files too (verified by their SHA-256)."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Back up the catalog: SQLite's online backup or pg_dump of one snapshot, plus the
    manifest of every store file a row points to (and, with --with-store, the files). Safe
    while others read and write; restore with `ftdb restore FOLDER`."""
    from ftdb.backup import backup

    summary = backup(open_catalog(require_current=False), folder, with_store=with_store)
    if as_json:
        print_json(summary.as_dict())
        return
    rows = sum(summary.tables.values())
    store = "copied" if summary.with_store else "listed (files not copied)"
    typer.echo(
        f"backup {summary.folder}: {summary.backend} catalog at revision {summary.revision}, "
        f"{len(summary.tables)} tables, {rows:,} rows; {summary.store_files} store files "
        f"({summary.store_bytes / 1e6:.1f} MB) {store}"
    )
    if summary.missing:
        typer.echo(
            f"warning: {len(summary.missing)} store file(s) rows point to are missing from the "
            f"store (first: {summary.missing[0]}); see `ftdb store verify`"
        )
