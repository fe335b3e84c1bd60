"""`ftdb flights`: sorties in the catalog."""

from __future__ import annotations

import typer

from app.cli.common import JSON_OPTION, ORPHAN_RUNS_OPTION, YES_OPTION, confirm, emit, open_catalog

app = typer.Typer(help="List and delete flights (sorties).")


@app.command("list")
def list_(
    aircraft: str | None = typer.Option(None, "--aircraft", "-a", help="Only this aircraft."),
    all_versions: bool = typer.Option(
        False, "--all-versions", help="Count records a newer version supersedes too."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """List flights with their record and maneuver counts (current record versions)."""
    rows = open_catalog().list_flights(aircraft, all_versions=all_versions)
    emit(
        rows,
        as_json,
        ["id", "aircraft", "sortie", "date", "crew", "records", "maneuvers"],
        "flights",
    )


@app.command("delete")
def delete(
    flight_ids: list[int] = typer.Argument(..., help="Flight ids."),
    orphan_runs: bool = ORPHAN_RUNS_OPTION,
    yes: bool = YES_OPTION,
) -> None:
    """Delete flights with all their records, as `ftdb records delete` does (audited)."""
    from ftdb.lifecycle import delete_flights

    cat = open_catalog()
    plan = delete_flights(cat, flight_ids, orphan_runs=orphan_runs, dry_run=True)
    confirm(plan.summary(), yes)
    typer.echo(delete_flights(cat, flight_ids, orphan_runs=orphan_runs).summary())
