"""`ftdb store`: the time-history store (gc, verify)."""

from __future__ import annotations

import re

import typer

from app.cli.common import JSON_OPTION, UsageError, open_catalog, print_json

app = typer.Typer(help="Maintain the time-history store.")

_UNITS = {"": 1.0, "s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0}


def parse_duration(text: str) -> float:
    """'3600', '90s', '30m', '1h', '2d' -> seconds; UsageError otherwise."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d*)?)\s*([smhd]?)\s*", text.lower())
    if m is None:
        raise UsageError(f"--grace {text!r}: give a duration such as 0, 90s, 30m, 1h or 2d")
    return float(m.group(1)) * _UNITS[m.group(2)]


@app.command()
def gc(
    dry_run: bool = typer.Option(False, "--dry-run", help="List orphans without removing them."),
    grace: str = typer.Option(
        "1h", "--grace", help="Keep files younger than this (0, 90s, 30m, 1h, 2d)."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Remove store files no catalog row references (left by interrupted ingests).

    Never removes a file younger than the grace period, nor one written since a running
    ingest, analysis or compatibility check took its lease."""
    from ftdb.store_gc import collect_garbage

    rep = collect_garbage(open_catalog(), grace_s=parse_duration(grace), dry_run=dry_run)
    if as_json:
        print_json(
            {
                "dry_run": dry_run,
                "removed": rep.removed,
                "kept": rep.kept,
                "leases": [lease.purpose for lease in rep.leases],
            }
        )
        return
    verb = "would remove" if dry_run else "removed"
    for key in rep.removed:
        typer.echo(f"{verb} {key}")
    kept = f"; kept {len(rep.kept)} unreferenced file(s) (young or leased)" if rep.kept else ""
    live = f"; {len(rep.leases)} writer(s) running (leases)" if rep.leases else ""
    typer.echo(f"{verb} {len(rep.removed)} orphan file(s){kept}{live}")


@app.command()
def verify(
    records: list[int] = typer.Argument(None, help="Record ids whose files to check."),
    all_files: bool = typer.Option(False, "--all", help="Check every file the catalog uses."),
    quick: bool = typer.Option(
        False, "--quick", help="Size and Parquet footer only (not every byte)."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Check store files against their content address; one line per damaged or missing
    file with the records, runs and checks it affects; exit 1 when any."""
    from ftdb.store_verify import verify_store

    if bool(records) == all_files:
        raise UsageError("name record ids or --all (not both)")
    rep = verify_store(open_catalog(), records=None if all_files else records, quick=quick)
    if as_json:
        print_json(rep.as_dict())
    else:
        for problem in rep.problems:
            typer.echo(problem.line())
        extra = f"; {rep.unreferenced} unreferenced (ftdb store gc)" if rep.unreferenced else ""
        typer.echo(
            f"checked {rep.checked} file(s), {rep.bytes / 1e6:.1f} MB ({rep.mode}) in "
            f"{rep.seconds:.1f} s: {len(rep.problems)} problem(s){extra}"
        )
    if rep.problems:
        raise typer.Exit(1)
