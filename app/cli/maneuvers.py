"""`ftdb maneuvers`: query, show, relabel and detect maneuvers."""

from __future__ import annotations

from dataclasses import replace as replace_result

import typer

from app.cli.common import (
    JSON_OPTION,
    UsageError,
    emit,
    emit_mapping,
    open_catalog,
    parse_key_values,
    print_json,
    write_csv,
)

app = typer.Typer(help="Query, show, relabel and detect maneuvers.")

QUERY_COLUMNS = [
    "id",
    "aircraft",
    "sortie",
    "record_id",
    "t_start",
    "t_end",
    "type",
    "input_type",
    "configuration",
    "altitude",
    "mach",
    "vcas",
    "quality",
    "runs",
]


@app.command("query")
def query(
    type_: list[str] = typer.Option(None, "--type", "-t", help="Maneuver type (repeatable)."),
    mach: str = typer.Option(None, "--mach", help="Mach range LO:HI (either side may be empty)."),
    alt: str = typer.Option(None, "--alt", help="Pressure altitude range LO:HI [m]."),
    cas: str = typer.Option(None, "--cas", help="Calibrated airspeed range LO:HI [m/s]."),
    qbar: str = typer.Option(None, "--qbar", help="Dynamic pressure range LO:HI [Pa]."),
    alpha: str = typer.Option(None, "--alpha", help="Trim angle of attack range LO:HI [rad]."),
    config: list[str] = typer.Option(
        None, "--config", "-c", help="Configuration KEY=VALUE (flaps, gear, speed_brake, ...)."
    ),
    quality: str = typer.Option(None, "--quality", help="Quality score range LO:HI in [0, 1]."),
    aircraft: str = typer.Option(None, "--aircraft", "-a", help="Aircraft name."),
    flight: str = typer.Option(None, "--flight", "-f", help="Flight id or sortie."),
    record: int = typer.Option(None, "--record", "-r", help="Record id."),
    limit: int = typer.Option(
        None, "--limit", help="At most this many rows (at least 1; default all)."
    ),
    all_versions: bool = typer.Option(
        False, "--all-versions", help="Include maneuvers of superseded record versions."
    ),
    as_json: bool = JSON_OPTION,
    as_csv: bool = typer.Option(False, "--csv", help="Print CSV on stdout."),
) -> None:
    """Find maneuvers by type, flight condition, configuration and quality (SI units).

    Maneuvers of a record that a newer version supersedes (`ftdb ingest --force`) are left
    out unless --all-versions or --record names the record.
    """
    from ftdb.query import ManeuverFilter, parse_range, query_maneuvers

    ranges = {
        "mach": ("--mach", mach),
        "altitude": ("--alt", alt),
        "vcas": ("--cas", cas),
        "qbar": ("--qbar", qbar),
        "alpha_trim": ("--alpha", alpha),
    }
    conditions = {k: parse_range(v, opt) for k, (opt, v) in ranges.items()}
    filt = ManeuverFilter(
        type=type_ or None,
        aircraft=aircraft,
        flight=flight,
        record=record,
        quality=parse_range(quality, "--quality"),
        config=parse_key_values(config),
        conditions={k: r for k, r in conditions.items() if r is not None},
        limit=_limit(limit),
        all_versions=all_versions,
    )
    df = query_maneuvers(open_catalog(), filt)
    if as_csv:
        write_csv(df)
    elif as_json:
        print_json(df.to_dict(orient="records"))
    else:
        emit(df.to_dict(orient="records"), False, QUERY_COLUMNS, f"{len(df)} maneuver(s)")


def _limit(limit: int | None) -> int | None:
    from ftdb.guards import check_limit

    check_limit(limit, "--limit")
    return limit


@app.command("show")
def show(
    maneuver_id: int = typer.Argument(..., help="Maneuver id."), as_json: bool = JSON_OPTION
) -> None:
    """Show one maneuver: labels, time range [s], condition, configuration, quality flags."""
    from ftdb.query import query_maneuvers

    df = query_maneuvers(open_catalog(), ids=[maneuver_id])
    if df.empty:
        raise UsageError(f"no maneuver {maneuver_id} (see `ftdb maneuvers query`)")
    row = df.iloc[0].to_dict()
    emit_mapping(row, as_json, title=f"maneuver {maneuver_id}")


@app.command("label")
def label(
    maneuver_id: int = typer.Argument(..., help="Maneuver id."),
    type_: str = typer.Option(None, "--type", "-t", help="New maneuver type."),
    input_type: str = typer.Option(None, "--input", help="New input type (doublet, 3211, ...)."),
    axis: str = typer.Option(None, "--axis", help="New axis (pitch, roll, yaw, ...)."),
    start: float = typer.Option(None, "--start", help="New start time [s since record start]."),
    end: float = typer.Option(None, "--end", help="New end time [s since record start]."),
    notes: str = typer.Option(None, "--notes", help="A note on the maneuver."),
) -> None:
    """Change a maneuver's labels or time range (recorded in the audit log with who and when)."""
    from ftdb.maneuvers import relabel

    cat = open_catalog()
    changes = relabel(
        cat,
        maneuver_id,
        type=type_,
        input_type=input_type,
        axis=axis,
        t_start=start,
        t_end=end,
        notes=notes,
    )
    if not changes:
        typer.echo(f"maneuver {maneuver_id}: nothing changed")
    for key, (old, new) in changes.items():
        typer.echo(f"maneuver {maneuver_id}: {key} {old} -> {new}")


@app.command("detect")
def detect(
    record: int = typer.Argument(..., help="Record id."),
    replace: bool = typer.Option(
        False,
        "--replace",
        help="Replace the record's automatic maneuvers (sidecar and manual ones are kept).",
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Detect the maneuvers of an ingested record (segmentation) and store them as automatic.

    With --replace, automatic maneuvers that analysis runs used are kept (the runs keep their
    inputs), and detected maneuvers overlapping them are not stored.
    """
    from ftdb.maneuvers import used_by_runs
    from ingest.segmentation.step import detect_record

    cat = open_catalog()
    with cat.session() as s:
        kept = sorted(used_by_runs(s, record, source="auto")) if replace else []
    res = detect_record(cat, record, replace=replace)
    if kept:
        note = f"automatic maneuver(s) {', '.join(map(str, kept))} kept: analysis runs used them"
        res = replace_result(res, replaced=res.replaced - len(kept), notes=(*res.notes, note))
    if as_json:
        print_json(
            {
                "record_id": res.record_id,
                "replaced": res.replaced,
                "rejected": res.rejected,
                "notes": list(res.notes),
                "maneuvers": list(res.maneuvers),
            }
        )
        return
    cols = ["id", "t_start", "t_end", "type", "input_type", "axis", "quality", "quality_flags"]
    title = f"record {record}: {len(res.maneuvers)} maneuver(s) stored"
    if res.replaced:
        title += f", {res.replaced} automatic replaced"
    emit(list(res.maneuvers), False, cols, title)
    for note in res.notes:
        typer.echo(f"note: {note}")
