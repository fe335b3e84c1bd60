"""`ftdb runs`: analysis runs, their provenance and reviews."""

from __future__ import annotations

import typer

from app.cli.common import JSON_OPTION, UsageError, emit, open_catalog, print_json

app = typer.Typer(help="List and show analysis runs; accept or reject them.")


@app.command("list")
def list_(
    kind: str = typer.Option(None, "--kind", "-k", help="derivatives, polar, ..."),
    status: str = typer.Option(None, "--status", help="running, done, warn, failed or abandoned."),
    limit: int = typer.Option(200, "--limit", help="At most this many (newest first)."),
    as_json: bool = JSON_OPTION,
) -> None:
    """List analysis runs: kind, method, model, status, maneuvers, review status (the run's
    verdict and its estimates' other verdicts, e.g. 'accepted, 1 estimate rejected')."""
    from sqlalchemy import select

    from ftdb.guards import RUN_KINDS, check_choice, check_limit
    from ftdb.models import AnalysisRun
    from ftdb.runs import list_runs
    from ftdb.vocab import RUN_STATUSES

    if status is not None:
        check_choice("--status", status, RUN_STATUSES)
    check_limit(limit, "--limit")
    cat = open_catalog()
    if kind is not None:
        with cat.session() as s:
            kinds = set(s.scalars(select(AnalysisRun.kind).distinct()))
        check_choice("--kind", kind, sorted(kinds | set(RUN_KINDS)))
    rows = list_runs(cat, kind=kind, status=status, limit=limit)
    cols = ["id", "kind", "method", "model", "status", "maneuvers", "review", "duration_s", "error"]
    emit(rows, as_json, cols, "analysis runs")


@app.command("show")
def show(run_id: int = typer.Argument(..., help="Run id."), as_json: bool = JSON_OPTION) -> None:
    """Show a run: settings, code version, input maneuvers with data hashes, estimates with
    both standard errors (plain Cramer-Rao and coloured-residual corrected), fit quality,
    iterations and cost, fit diagnostics, modes, validation, the warnings of a 'warn' run and
    its reviews: the text shows what --json has."""
    from ftdb.runs import run_summary

    data = run_summary(open_catalog(), run_id)
    if as_json:
        print_json(data)
        return
    from app.cli.run_view import show_run

    show_run(data)


@app.command("review")
def review(
    run_id: int = typer.Argument(..., help="Run id."),
    verdict: str = typer.Argument(..., help="accepted, rejected or repeat."),
    comment: str = typer.Option(
        "", "--comment", "-m", help="Why (needed to reject or repeat; at most 2000 characters)."
    ),
    estimate: int = typer.Option(None, "--estimate", help="Review one estimate of the run."),
) -> None:
    """Accept or reject a run (or one estimate) with a comment; audited. Only a done or warn
    run can be accepted."""
    from ftdb.liveness import sweep_abandoned
    from ftdb.permissions import check
    from ftdb.runs import add_review

    cat = open_catalog()
    check(cat, "accept" if verdict == "accepted" else "flag")  # who reviews: the login
    sweep_abandoned(cat.engine)  # a run whose process died is abandoned, not acceptable
    rid = add_review(cat, run_id, verdict, comment, estimate_id=estimate)
    typer.echo(f"review {rid}: run {run_id} {verdict}")


@app.command("sweep")
def sweep(
    stale_after: float = typer.Option(
        None,
        "--stale-after",
        help="Seconds without a heartbeat after which a running run is abandoned "
        "(default: ftdb.liveness.STALE_AFTER_S, 300).",
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Mark running runs whose process died (gone from this host, or no heartbeat for
    --stale-after seconds) as abandoned; safe to run at any time, e.g. from cron."""
    from ftdb.liveness import STALE_AFTER_S, sweep_abandoned

    if stale_after is not None and not stale_after > 0:
        raise UsageError(f"--stale-after must be a positive number of seconds, not {stale_after}")
    cat = open_catalog()
    marked = sweep_abandoned(cat.engine, stale_after=stale_after or STALE_AFTER_S)
    if as_json:
        print_json(marked)
        return
    for row in marked:
        typer.echo(f"run {row['id']}: abandoned ({row['reason']})")
    typer.echo(f"{len(marked)} run(s) marked abandoned")
