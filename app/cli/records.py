"""`ftdb records`: ingested files."""

from __future__ import annotations

from typing import Any

import typer

from app.cli.common import (
    JSON_OPTION,
    ORPHAN_RUNS_OPTION,
    YES_OPTION,
    CliError,
    confirm,
    emit,
    emit_mapping,
    open_catalog,
    parse_fixed_values,
    parse_key_values,
    print_json,
    split_names,
)

app = typer.Typer(
    help="List, show, correct and delete ingested records (one per file); check them (compat)."
)


@app.command("list")
def list_(
    flight: int | None = typer.Option(None, "--flight", "-f", help="Only this flight id."),
    all_versions: bool = typer.Option(
        False, "--all-versions", help="Include records a newer version supersedes."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """List records: source file, format, size, hash, duration [s], channel count. A record
    that a newer version of the same file supersedes (`ftdb ingest --force`) is listed only
    with --all-versions."""
    rows = open_catalog().list_records(flight, all_versions=all_versions)
    cols = ["id", "flight_id", "source_name", "format", "version", "duration_s", "channels"]
    emit(rows, as_json, [*cols, "superseded"] if all_versions else cols, "records")


@app.command("delete")
def delete(
    record_ids: list[int] = typer.Argument(..., help="Record ids."),
    orphan_runs: bool = ORPHAN_RUNS_OPTION,
    yes: bool = YES_OPTION,
) -> None:
    """Delete records with their channels, checks and maneuvers (audited). Refused when
    analysis runs used the maneuvers, unless --orphan-runs. `ftdb store gc` then removes the
    store files no record uses."""
    from ftdb.lifecycle import delete_records

    cat = open_catalog()
    plan = delete_records(cat, record_ids, orphan_runs=orphan_runs, dry_run=True)
    confirm(plan.summary(), yes)
    typer.echo(delete_records(cat, record_ids, orphan_runs=orphan_runs).summary())


@app.command("audit")
def audit(
    record_id: int | None = typer.Argument(None, help="Only this record (default: all)."),
    limit: int = typer.Option(50, "--limit", help="At most this many entries (newest first)."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Who ingested, detected, moved or deleted records and flights, when, and what changed
    (the audit log)."""
    import json

    from ftdb.guards import check_limit

    check_limit(limit, "--limit")
    entities = ("record",) if record_id is not None else ("record", "flight")
    rows = open_catalog().audit_entries(entities, record_id, limit=limit)
    if not as_json:
        rows = [{**r, "changes": json.dumps(r["changes"], default=str)[:120]} for r in rows]
    emit(rows, as_json, ["at", "user", "entity", "entity_id", "action", "changes"], "audit log")


@app.command("set")
def set_(
    record_id: int = typer.Argument(..., help="Record id."),
    aircraft: str | None = typer.Option(
        None, "--aircraft", "-a", help="Move the record to this aircraft (same sortie)."
    ),
    flight: str | None = typer.Option(
        None, "--flight", "-f", help="Move it to this flight: an id, or a sortie (created if new)."
    ),
    configuration: str | None = typer.Option(
        None, "--configuration", "-c", help="The record's configuration (a name of its aircraft)."
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Correct a record's aircraft, flight or configuration (audited); its maneuvers follow,
    with their configuration, mass and CG derived again from the record's data."""
    from ingest.reassign import set_record

    res = set_record(
        open_catalog(), record_id, aircraft=aircraft, flight=flight, configuration=configuration
    )
    if as_json:
        print_json(res)
        return
    for key, (old, new) in res["record"].items():
        typer.echo(f"record {record_id}: {key} {old} -> {new}")
    typer.echo(f"record {record_id}: {len(res['maneuvers'])} maneuver(s) changed")
    if res["runs"]:
        ids = ", ".join(map(str, res["runs"]))
        typer.echo(f"note: runs {ids} used these maneuvers with their former values")
    for note in res["notes"]:
        typer.echo(f"note: {note}")


@app.command("show")
def show(
    record_id: int = typer.Argument(..., help="Record id."), as_json: bool = JSON_OPTION
) -> None:
    """Show one record with its store files and channels (units SI)."""
    data = open_catalog().record_detail(record_id)
    emit_mapping(data, as_json, title=f"record {record_id}")
    if not as_json:
        cols = [
            "name",
            "source_name",
            "unit",
            "source_unit",
            "sample_rate_hz",
            "derived",
            "min",
            "max",
        ]
        emit(data["channel_list"], False, cols, "channels")


@app.command("compat")
def compat(
    record_ids: list[int] = typer.Argument(
        None, help="Record id (several with --joint; none with --joint --flight/--campaign)."
    ),
    maneuvers: str | None = typer.Option(
        None, "--maneuvers", "-m", help="Maneuver ids of the record ('3,5,7-9'; default all)."
    ),
    joint: bool = typer.Option(
        False,
        "--joint",
        help="One joint fit over the maneuvers (of the records, --maneuvers, --flight or "
        "--campaign): shared sensor errors, initial states and wind per maneuver; one result "
        "per sensor group.",
    ),
    flight: str | None = typer.Option(None, "--flight", help="With --joint: flight id or sortie."),
    campaign: str | None = typer.Option(
        None, "--campaign", help="With --joint: campaign id or name."
    ),
    share: list[str] = typer.Option(
        [],
        "--share",
        help="With --joint: GROUP=SCOPE over the profile's [compatibility.sharing], e.g. "
        "vanes=flight, accelerometers=record, wind=maneuver, wind_d=flight (groups vanes, "
        "airspeed, accelerometers, gyros, attitude, altitude; scopes campaign, flight, "
        "record, maneuver, fixed; wind (horizontal) and wind_d: maneuver, record, flight, "
        "fixed; default wind_d=fixed). Repeatable.",
    ),
    whole: bool = typer.Option(
        False, "--whole", help="One fit over the whole record, in windows (see --window)."
    ),
    window: float = typer.Option(
        60.0, "--window", help="Window length [s] of a whole-record fit (initial states, wind)."
    ),
    priors: str | None = typer.Option(
        None,
        "--priors",
        help="'whole': fit the whole record first (stored as with --whole), then check each "
        "maneuver with the record's sensor estimates and standard errors as priors; 'none': "
        "nominal priors (default: the profile's [compatibility] priors, else none).",
    ),
    free: str | None = typer.Option(
        None,
        "--free",
        help="The parameters to estimate, e.g. 'ax_bias,...,u0,v0,w0,phi0,theta0' (replaces "
        "the default set; names in docs/compatibility.md).",
    ),
    fix: str | None = typer.Option(
        None, "--fix", help="Parameters held fixed, e.g. 'alpha_scale=1.06,wind_d=0'."
    ),
    settings: list[str] = typer.Option(
        [],
        "--set",
        help="KEY=VALUE of the check's configuration, e.g. attitude_biases=on, "
        "input_scale_factors=on, estimate_wind=off (wind held at zero or its --fix values), "
        "calm_air=on, initial_states=first_sample, colored_residuals=on, "
        "method=output_error. Repeatable.",
    ),
    profile: str | None = typer.Option(
        None,
        "--profile",
        "-p",
        help="Channel profile (built-in name or TOML file; default: the record's built-in one).",
    ),
    as_json: bool = JSON_OPTION,
) -> None:
    """Run the compatibility check (flight-path reconstruction) on an ingested record, per
    maneuver or over the whole record; stores check results with their measured and
    reconstructed time histories (the analyses then apply the corrections). With --joint,
    one fit over several maneuvers, records, a flight or a campaign (its corrections then
    take precedence)."""
    from ingest.compatibility import run_on_record

    record_ids = list(record_ids or [])
    if joint:
        if whole or priors is not None:
            raise CliError("--joint fits maneuvers together: not with --whole or --priors")
        _compat_joint(record_ids, _ids(maneuvers), flight, campaign, share, free, fix,
                      settings, profile, as_json)  # fmt: skip
        return
    if flight is not None or campaign is not None or share:
        raise CliError("--flight, --campaign and --share are for --joint")
    if len(record_ids) != 1:
        raise CliError("give one record id (several records: add --joint)")
    record_id = record_ids[0]
    res = _call(
        run_on_record, open_catalog(), record_id, maneuver_ids=_ids(maneuvers),
        whole_record=whole, window_s=window, free=split_names(free), fixed=_fixed(fix),
        settings=parse_key_values(settings, "--set"), profile=profile, priors=priors,
    )  # fmt: skip
    with_priors = any(c["figures"].get("priors") for c in res.checks)
    rows = [
        {
            "check": c["id"],
            "maneuver": c["maneuver_id"] if c["maneuver_id"] is not None else "record",
            "verdict": c["verdict"],
            "converged": c["figures"].get("converged"),
            "windows": len(c["figures"].get("windows") or []) or None,
            **({"priors": c["figures"].get("priors")} if with_priors else {}),
            "message": c["message"],
        }
        for c in res.checks
    ]
    params = [
        {"check": c["id"], "parameter": p["name"], "value": p["value"],
         "std error": p["std_error"], "unit": p["unit"], "free": p["free"]}
        for c in res.checks
        for p in c["figures"].get("parameters", [])
        if p.get("channel")
    ]  # fmt: skip
    _report(res, as_json, rows, f"record {record_id}: compatibility", params, res.notes)


def _call(fn: Any, *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``, a ``CompatibilityError`` as a one-line CLI error."""
    from ingest.compatibility import CompatibilityError

    try:
        return fn(*args, **kwargs)
    except CompatibilityError as exc:
        raise CliError(str(exc)) from exc


def _report(
    res: Any, as_json: bool, rows: list[dict], title: str, params: list[dict], notes: Any
) -> None:
    """Print a compatibility run: its JSON, or the checks, the sensor errors and notes."""
    if as_json:
        print_json(res.to_dict())
        return
    emit(rows, False, title=title)
    if params:
        emit(params, False, title="sensor errors (measured = scale * true + bias; SI)")
    for line in notes:
        typer.echo(f"note: {line}")


def _compat_joint(
    record_ids: list[int],
    maneuver_ids: list[int] | None,
    flight: str | None,
    campaign: str | None,
    share: list[str],
    free: str | None,
    fix: str | None,
    settings: list[str],
    profile: str | None,
    as_json: bool,
) -> None:
    """`ftdb records compat --joint`: the joint fit and its per-group results."""
    from ingest.compatibility.joint_step import run_joint

    if record_ids and maneuver_ids:
        raise CliError("--joint: give records or --maneuvers, not both")
    res = _call(
        run_joint, open_catalog(), record_ids=record_ids, maneuver_ids=maneuver_ids or (),
        flight=flight, campaign=campaign, free=split_names(free), fixed=_fixed(fix),
        settings=parse_key_values(settings, "--set"), profile=profile,
        sharing=parse_key_values(share, "--share"),
    )  # fmt: skip
    rows = [
        {"check": c["id"], "group": c["group"], "key": c["key"], "verdict": c["verdict"],
         "maneuvers": len(c["figures"].get("maneuvers") or []), "message": c["message"]}
        for c in res.checks
    ]  # fmt: skip
    title = f"joint compatibility: {len(res.maneuvers)} maneuvers of records "
    params = [
        {
            "group": c["group"], "key": p["key"], "parameter": p["name"], "value": p["value"],
            "std error": p["std_error"], "unit": p["unit"], "free": p["free"],
            "top maneuver": max(p["information"].items(), key=lambda kv: kv[1], default=("", 0))[0],
        }
        for c in res.checks
        for p in c["figures"].get("parameters", [])
    ]  # fmt: skip
    _report(res, as_json, rows, title + ", ".join(map(str, res.records)), params,
            (*res.skipped, *res.notes))  # fmt: skip


def _fixed(text: str | None) -> dict[str, float]:
    return parse_fixed_values(text, "alpha_scale=1.06")


def _ids(text: str | None) -> list[int] | None:
    """'3,5,7-9' -> [3, 5, 7, 8, 9]."""
    if text is None:
        return None
    out: list[int] = []
    for term in split_names(text) or []:
        lo, sep, hi = term.partition("-")
        try:
            out.extend(range(int(lo), int(hi) + 1) if sep else [int(lo)])
        except ValueError:
            raise CliError(f"--maneuvers {term!r}: use ids such as '3,5,7-9'") from None
    return out
