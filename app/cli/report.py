"""`ftdb report`: flight and campaign reports as self-contained HTML and PDF."""

from __future__ import annotations

from pathlib import Path

import typer

from app.cli.common import open_catalog

app = typer.Typer(help="Write flight and campaign reports (HTML and PDF).")

OUT = typer.Option(Path("."), "--out", "-o", help="Folder the report files go to.")
PDF = typer.Option(True, "--pdf/--no-pdf", help="Also print the PDF (needs Chromium).")


def _write(kind: str, name: str, out: Path, with_pdf: bool) -> None:
    from app.report import data
    from app.report.write import file_stem, write_report

    cat = open_catalog()
    collect = data.flight_snapshot if kind == "flight" else data.campaign_snapshot
    snap = collect(cat, name)
    stem = file_stem(kind, snap["name"])
    done = write_report(snap, out, stem, with_pdf=with_pdf)
    typer.echo(f"wrote {done.html}")
    if done.pdf is not None:
        typer.echo(f"wrote {done.pdf}")
    if done.pdf_refused:
        from ftdb.catalog import RequestError

        raise RequestError(done.pdf_refused)


@app.command("flight")
def flight(
    flight: str = typer.Argument(..., help="Sortie (or flight id)."),
    out: Path = OUT,
    with_pdf: bool = PDF,
) -> None:
    """Report one flight: summary, maneuvers, checks, estimates against predicted, polars,
    coverage, handling qualities, reviews."""
    _write("flight", flight, out, with_pdf)


@app.command("campaign")
def campaign(
    campaign: str = typer.Argument(..., help="Campaign name (or id)."),
    out: Path = OUT,
    with_pdf: bool = PDF,
) -> None:
    """Report one campaign: every flight that flew its test points, and its coverage."""
    _write("campaign", campaign, out, with_pdf)
