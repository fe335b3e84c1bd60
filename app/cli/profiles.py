"""`ftdb profiles`: list, show and check channel profiles."""

from __future__ import annotations

from pathlib import Path

import typer

from app.cli.common import (
    JSON_OPTION,
    CliError,
    emit,
    emit_mapping,
    print_json,
    print_table,
    require_files,
)

app = typer.Typer(help="Channel profiles: source channel -> canonical name, unit, sign.")


@app.command("list")
def list_(as_json: bool = JSON_OPTION) -> None:
    """List the built-in profiles (name, version, channel count, hash)."""
    from ingest.profiles import builtin_profiles, load_profile

    rows = []
    for path in builtin_profiles().values():
        prof = load_profile(path)
        rows.append(
            {
                "name": prof.name,
                "version": prof.version,
                "channels": len(prof.channels),
                "file": path.name,
                "hash": prof.content_hash[:12],
                "description": prof.description,
            }
        )
    emit(rows, as_json, ["name", "version", "channels", "hash", "description"], "profiles")


@app.command("show")
def show(
    profile: str = typer.Argument(..., help="Built-in profile name or TOML file."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Show a profile's mappings (source -> canonical, unit, scale, offset, sign)."""
    from ingest.profiles import ProfileError, load_profile

    try:
        prof = load_profile(profile)
    except ProfileError as exc:
        raise CliError(str(exc)) from None
    rows = [
        {
            "source": m.source,
            "canonical": m.canonical,
            "unit": m.unit,
            "scale": m.scale,
            "offset": m.offset,
            "sign": int(m.sign),
            "optional": m.optional,
        }
        for m in prof.channels.values()
    ]
    head = {
        "name": prof.name,
        "version": prof.version,
        "hash": prof.content_hash,
        "time_channel": prof.time.channel,
        "time_format": prof.time.format,
        "positions": {k: list(v) for k, v in prof.positions.items()},
        "sign_convention": dict(prof.sign_convention),
    }
    if as_json:
        print_json({**head, "channels": rows, "compatibility": dict(prof.compatibility)})
        return
    emit_mapping(head, False, title=f"profile {prof.label}")
    print_table(rows, None, "channels")


@app.command("check")
def check(
    profile: str = typer.Argument(..., help="Built-in profile name or TOML file."),
    file: Path = typer.Argument(..., help="A data file to check the profile against."),
    fmt: str | None = typer.Option(None, "--format", help="Reader name (else detected)."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Show what maps and what does not: each channel of FILE and what it becomes.

    Reads channel headers only. Exit status 1 when the profile names channels absent from
    the file or a unit cannot be converted.
    """
    require_files([file], folders=True)
    from ingest.profiles import ProfileError, load_profile, plan_mapping
    from ingest.readers import registry
    from ingest.record import ReaderError

    try:
        prof = load_profile(profile)
        record = registry.read(file, format=fmt, profile=prof, header_only=True)
    except (ProfileError, ReaderError) as exc:
        raise CliError(str(exc)) from None
    except KeyError as exc:
        raise CliError(str(exc.args[0]) if exc.args else "unknown format") from None
    problem = None
    try:
        plan = plan_mapping(prof, record, path=file)
    except ReaderError as exc:
        problem = str(exc)
        plan = None
    rows = []
    if plan is not None:
        for c in plan.channels:
            rows.append(
                {
                    "source": c.source,
                    "status": c.status,
                    "target": c.target,
                    "source_unit": c.source_unit,
                    "unit": c.unit,
                    "scale": c.scale,
                    "offset": c.offset,
                    "note": c.note,
                }
            )
        for m in plan.missing:
            rows.append({"source": m, "status": "missing", "target": prof.channels[m].target})
        for m in plan.missing_optional:
            rows.append(
                {"source": m, "status": "missing (optional)", "target": prof.channels[m].target}
            )
    summary = {
        "profile": prof.label,
        "file": str(file),
        "format": record.format,
        "mapped": sum(r["status"] in ("mapped", "canonical") for r in rows),
        "unmapped": sum(r["status"] == "unmapped" for r in rows),
        "missing": len(plan.missing) if plan else None,
        "error": problem,
    }
    if as_json:
        print_json({**summary, "channels": rows})
    else:
        emit_mapping(summary, False, title=f"{prof.label} on {file.name}")
        print_table(
            rows,
            ["source", "status", "target", "source_unit", "unit", "scale", "offset", "note"],
            "channels",
        )
    if problem:
        raise CliError(problem)
    if plan is not None and plan.missing:
        raise CliError(
            f"{file}: channel {plan.missing[0]!r}: profile {prof.label} maps "
            f"{len(plan.missing)} channel(s) absent from the file: {', '.join(plan.missing)}"
        )
