"""`ftdb ingest PATH...`: ingest files and folders, one record per file, all or nothing."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import typer

from app.cli.common import JSON_OPTION, CliError, open_catalog, parse_key_values, print_json

app = typer.Typer(
    help="Ingest files and folders (recursive): map, derive, check, store.",
    invoke_without_command=True,
    no_args_is_help=True,
    # options may follow the paths (a Click group stops option parsing at the first argument)
    context_settings={"allow_interspersed_args": True},
)

COLUMNS = ["file", "status", "record", "channels", "duration_s", "checks"]


@app.callback(invoke_without_command=True)
def ingest(
    paths: list[Path] = typer.Argument(..., help="Files or folders (searched recursively)."),
    aircraft: str | None = typer.Option(
        None, "--aircraft", "-a", help="Aircraft name (else the sidecar's)."
    ),
    flight: str | None = typer.Option(
        None, "--flight", "-f", help="Flight sortie (else the sidecar's, else the file stem)."
    ),
    profile: str | None = typer.Option(
        None, "--profile", "-p", help="Channel profile: built-in name or TOML file."
    ),
    config: list[str] = typer.Option(
        [],
        "--config",
        "-c",
        help="KEY=VALUE: compat=on|off, checks=on|off, derive=on|off, segment=on|off, "
        "chunk_rows=N, configuration=NAME. Repeatable.",
    ),
    fmt: str | None = typer.Option(
        None, "--format", help="Reader name (csv, parquet, mat, mat73, hdf5, mdf4, ulog, ch10)."
    ),
    force: bool = typer.Option(
        False, "--force", help="Ingest again a file already in the catalog (a new version)."
    ),
    parallel: int = typer.Option(
        1,
        "--parallel",
        "-j",
        min=1,
        help="Files at once, on a local Dask cluster of this many processes (1: one by one).",
    ),
    scheduler: str | None = typer.Option(
        None,
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="Ingest on a running Dask scheduler's workers (default: FTDB_SCHEDULER with "
        "--parallel).",
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Ingest PATH... and print a summary (file, status, channels, duration, checks).

    Each failed file is one line `error: FILE...` on stderr (no table when every file failed).
    Exit status 1 when any file failed; failed files leave catalog and store unchanged.
    """
    options = parse_key_values(config)
    missing = [str(p) for p in paths if not p.exists()]
    if missing:  # answered before the pipeline's imports (numpy, pyarrow, the readers)
        raise CliError(f"{missing[0]}: no such file or folder")
    from ingest.pipeline import ingest_paths, iter_files

    cat = open_catalog()
    files = iter_files(paths)
    if not files:
        raise CliError("no files to ingest under " + ", ".join(str(p) for p in paths))
    # numpy's RuntimeWarnings (NaN in a statistic) are no message for the user: the quality
    # checks report NaN samples; readers keep library messages in the record's warnings
    warnings.simplefilter("ignore", RuntimeWarning)
    show_bar = not as_json and sys.stderr.isatty()
    kwargs = dict(aircraft=aircraft, flight=flight, profile=profile, config=options, force=force)
    if parallel > 1 or scheduler:
        results = _parallel(cat, files, fmt, kwargs, parallel, scheduler, show_bar)
    elif show_bar:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.percentage:>3.0f}%"),
            TimeElapsedColumn(),
            transient=True,
        ) as bar:
            tasks: dict[str, int] = {}

            def progress(path: str, frac: float, msg: str) -> None:
                if path not in tasks:
                    tasks[path] = bar.add_task(Path(path).name, total=1.0)
                bar.update(tasks[path], completed=frac, description=f"{Path(path).name} [{msg}]")

            results = ingest_paths(cat, files, fmt=fmt, progress=progress, **kwargs)
    else:
        results = ingest_paths(cat, files, fmt=fmt, **kwargs)

    failed = [r for r in results if r.status == "failed"]
    if as_json:
        print_json(
            {
                "results": [r.as_dict() for r in results],
                "ingested": sum(r.status == "ingested" for r in results),
                "skipped": sum(r.status == "skipped" for r in results),
                "failed": len(failed),
            }
        )
    elif len(failed) < len(results):
        # a table only when something was ingested or skipped; each error is one stderr line
        from app.cli.common import print_table

        rows = [
            {
                "file": Path(r.path).name,
                "status": r.status if r.version in (None, 1) else f"{r.status} (v{r.version})",
                "record": r.record_id,
                "channels": r.channels or None,
                "duration_s": round(r.duration_s, 3) if r.duration_s else None,
                "checks": _checks_text(r.checks) if r.checks else None,
            }
            for r in results
        ]
        print_table(rows, COLUMNS, title="ingest")
    for r in failed:  # with --json a JSON error line, as app.cli.main writes one
        line = json.dumps({"error": r.error}) if as_json else f"error: {r.error}"
        sys.stderr.write(line + "\n")
    if failed:
        # sys.exit, not typer.Exit: under main()'s standalone_mode=False click would turn
        # typer.Exit into a return value and the exit status would be lost
        sys.exit(1)


def _parallel(cat, files, fmt, kwargs, workers: int, scheduler: str | None, show_bar: bool):
    """The files as Dask tasks (ingest.parallel), one progress line per finished file."""
    from ingest.parallel import ingest_parallel

    try:
        if not show_bar:
            return ingest_parallel(cat, files, workers=workers, scheduler=scheduler, fmt=fmt,
                                   **kwargs)  # fmt: skip
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

        with Progress(TextColumn("ingest"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("{task.description}"), transient=True) as bar:  # fmt: skip
            task = bar.add_task("", total=len(files))

            def done(n: int, total: int, r) -> None:
                bar.update(task, completed=n, description=f"{Path(r.path).name} {r.status}")

            return ingest_parallel(cat, files, workers=workers, scheduler=scheduler, fmt=fmt,
                                   done=done, **kwargs)  # fmt: skip
    except ValueError as exc:  # a scheduler that is not an address
        raise CliError(str(exc)) from None


def _checks_text(counts: dict[str, int]) -> str:
    return (
        f"{counts.get('pass', 0)} pass, {counts.get('warn', 0)} warn, {counts.get('fail', 0)} fail"
    )
