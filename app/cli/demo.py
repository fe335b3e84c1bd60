"""`ftdb demo`: simulate demo flights with known truth and build a catalog from them."""

from __future__ import annotations

from pathlib import Path

import typer

from app.cli.common import JSON_OPTION, emit, open_catalog, print_json


def command(
    data_dir: Path = typer.Option(
        None, "--data-dir", help="Where the demo files go (default: ftdb-data/demo)."
    ),
    quick: bool = typer.Option(False, "--quick", help="A smaller set of flights (seconds)."),
    seed: int = typer.Option(0, "--seed", help="Random seed of noise and turbulence."),
    no_analyses: bool = typer.Option(False, "--no-analyses", help="Stop after ingest."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Simulate sorties of two aircraft (6-DOF, known derivatives, drag polar and sensor
    errors), write them as real files with a separate truth file, then initialise the
    catalog, add the aircraft, ingest the flights, check their compatibility and run the
    analyses, in parallel where they do not depend on each other (one line per step)."""
    from app.demo import run_demo

    cat = open_catalog(require_current=False)
    out = data_dir or Path(cat.settings.data).parent / "demo"
    say = (lambda _msg: None) if as_json else typer.echo
    summary = run_demo(cat, out, quick=quick, seed=seed, analyses=not no_analyses, say=say)
    if as_json:
        print_json(summary.__dict__)
        return
    emit(
        cat.list_flights(),
        False,
        ["id", "aircraft", "sortie", "date", "records", "maneuvers"],
        "demo flights",
    )
    typer.echo(
        f"{summary.maneuvers} maneuvers, {len(summary.runs)} analysis run(s); "
        f"done in {summary.timings.get('total_s', 0):.1f} s. Next: ftdb maneuvers query, ftdb app"
    )
