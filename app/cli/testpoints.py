"""`ftdb testpoints`: test matrices, matching flown maneuvers, coverage."""

from __future__ import annotations

from pathlib import Path

import typer

from app.cli.common import JSON_OPTION, emit, open_catalog, print_json, require_files

app = typer.Typer(help="Import test matrices, match maneuvers to test points, report coverage.")


@app.command("import")
def import_(
    campaign: str = typer.Argument(..., help="Campaign name (created when new)."),
    file: Path = typer.Argument(..., help="Test matrix, CSV or TOML (see docs/testpoints.md)."),
    aircraft: str = typer.Option(None, "--aircraft", "-a", help="Aircraft of the campaign."),
) -> None:
    """Import planned test points (altitude [m], Mach or CAS [m/s], tolerances, configuration)."""
    require_files([file])
    from ftdb.testpoints import import_matrix_file, match

    cat = open_catalog()
    camp_id = import_matrix_file(cat, campaign, file, aircraft=aircraft)
    matched = sum(v is not None for v in match(cat, camp_id).values())
    typer.echo(f"campaign {campaign} ({camp_id}): imported {file}; {matched} maneuver(s) matched")


@app.command("list")
def list_(as_json: bool = JSON_OPTION) -> None:
    """List campaigns."""
    from ftdb.testpoints import list_campaigns

    emit(list_campaigns(open_catalog()), as_json, title="campaigns")


@app.command("match")
def match_(campaign: str = typer.Argument(..., help="Campaign name or id.")) -> None:
    """Assign every maneuver to the closest test point within tolerance."""
    from ftdb.testpoints import match

    result = match(open_catalog(), campaign)
    n = sum(v is not None for v in result.values())
    typer.echo(f"{n} maneuver(s) matched to test points of {campaign}")


@app.command("coverage")
def coverage_(
    campaign: str = typer.Argument(..., help="Campaign name or id."),
    rematch: bool = typer.Option(True, "--rematch/--no-rematch", help="Match maneuvers first."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Planned / flown / accepted / needs-repeat status of every test point."""
    from ftdb.testpoints import coverage, coverage_summary, match

    cat = open_catalog()
    if rematch:
        match(cat, campaign)
    rows = coverage(cat, campaign)
    if as_json:
        print_json({"summary": coverage_summary(rows), "test_points": rows})
        return
    cols = [
        "name",
        "maneuver_type",
        "altitude",
        "mach",
        "vcas",
        "configuration",
        "maneuvers",
        "best_quality",
        "runs",
        "status",
    ]
    emit(rows, False, cols, f"coverage of {campaign}")
    typer.echo(", ".join(f"{k}: {v}" for k, v in coverage_summary(rows).items()))
