"""`ftdb aero`: aerodynamic databases from accepted flight estimates (build, list, show,
export, validate)."""

from __future__ import annotations

from pathlib import Path

import typer

from app.cli.common import JSON_OPTION, UsageError, emit_mapping, open_catalog, print_json

app = typer.Typer(help="Aerodynamic databases from accepted flight estimates.")

FORMATS = ("jsbsim", "csv", "npz")


def _breakpoints(items: list[str] | None) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for item in items or []:
        name, sep, values = item.partition("=")
        try:
            vals = [float(v) for v in values.split(",") if v.strip()]
        except ValueError:
            vals = []
        if not sep or len(vals) < 2:
            raise UsageError(f"--breakpoints {item!r}: give AXIS=V1,V2,... (SI: alpha in rad)")
        out[name.strip()] = vals
    return out


@app.command()
def build(
    aircraft: str = typer.Argument(..., help="Aircraft name or id."),
    configuration: str = typer.Option(None, "--configuration", "-c",
                                      help="Configuration (default: the reference, first)."),
    axes: str = typer.Option("alpha,mach", "--axes",
                             help="Table axes: alpha, mach, altitude, qbar."),
    breakpoints: list[str] = typer.Option(None, "--breakpoints",
                                          help="AXIS=V1,V2,... (SI), repeatable."),
    prior_fraction: float = typer.Option(0.2, "--prior-fraction",
                                         help="Prior SE as a fraction of the prediction."),
    as_json: bool = JSON_OPTION,
) -> None:  # fmt: skip
    """Fit and fuse the accepted estimates into a new database version."""
    from analysis.jobs.aero import build_database

    names = [a.strip() for a in axes.split(",") if a.strip()]
    bps = _breakpoints(breakpoints)
    res = build_database(open_catalog(), aircraft, configuration=configuration, axes=names,
                         breakpoints=bps, prior_fraction=prior_fraction)  # fmt: skip
    shown = res if as_json else {k: v for k, v in res.items() if k != "diagnostics"}
    emit_mapping(shown, as_json, title=f"aero database {res['aircraft']} {res['configuration']}")
    for w in res["warnings"]:
        typer.echo(f"warn: {w}", err=True)


@app.command("list")
def list_(
    aircraft: str = typer.Argument(None, help="Aircraft name or id (default: all)."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Stored database versions, newest first."""
    from analysis.jobs.aero import list_databases

    rows = list_databases(open_catalog(), aircraft)
    if as_json:
        print_json(rows)
        return
    for r in rows:
        tic = r["validation"].get("summary") or {}
        note = (f"  TIC updated {tic['updated_mean']:.3f} / predicted {tic['predicted_mean']:.3f}"
                if tic else "")  # fmt: skip
        typer.echo(f"{r['id']:>4} {r['aircraft']} {r['configuration']} v{r['version']} "
                   f"{r['status']} runs {r['runs']}{note}")  # fmt: skip


@app.command()
def show(
    aircraft: str = typer.Argument(..., help="Aircraft name or id."),
    configuration: str = typer.Option(
        None, "--configuration", "-c", help="Configuration (default: the reference, first)."
    ),
    version: int = typer.Option(None, "--version", help="Version (default: newest)."),
    as_json: bool = JSON_OPTION,
) -> None:
    """A database version: each coefficient's prior and its range over the grid."""
    import numpy as np

    from analysis.jobs.aero import load_database

    summary, tables = load_database(open_catalog(), aircraft, configuration=configuration,
                                    version=version)  # fmt: skip
    rows = []
    diagnostics = summary["diagnostics"]
    for n, c in tables.coefficients.items():
        scale = (diagnostics.get(n) or {}).get("repeats", {}).get("scale", 1.0)
        rows.append({"coefficient": n, "prior": c.prior, "prior_se": c.prior_se,
                     "min": float(np.min(c.value)), "max": float(np.max(c.value)),
                     "nodes_with_flight": int((c.n_points > 0).sum()),
                     "max_flight_weight": float(np.max(c.flight_weight)),
                     "se_scale": float(scale)})  # fmt: skip
    if as_json:
        print_json({**summary, "coefficients": rows})
        return
    text = {k: v for k, v in summary.items() if k != "diagnostics"}
    emit_mapping(text, False, title=f"aero database v{summary['version']}")
    for r in rows:
        scaled = f"  bounds x{r['se_scale']:.2g} (repeats)" if r["se_scale"] > 1.0 else ""
        typer.echo(f"{r['coefficient']:>7} prior {r['prior']:+.4g} (SE {r['prior_se']:.3g})  "
                   f"table {r['min']:+.4g} .. {r['max']:+.4g}  flight nodes "
                   f"{r['nodes_with_flight']}{scaled}")  # fmt: skip


@app.command()
def export(
    aircraft: str = typer.Argument(..., help="Aircraft name or id."),
    out: Path = typer.Option(..., "--out", "-o", help="Output file (folder for jsbsim-aircraft)."),
    fmt: str = typer.Option("jsbsim", "--format", "-f",
                            help="jsbsim (<aerodynamics> XML), csv, npz, jsbsim-aircraft."),
    configuration: str = typer.Option(
        None, "--configuration", "-c", help="Configuration (default: the reference, first)."
    ),
    version: int = typer.Option(None, "--version", help="Database version (default: newest)."),
) -> None:  # fmt: skip
    """Write a database version for a simulator."""
    if fmt not in (*FORMATS, "jsbsim-aircraft"):
        raise UsageError(f"--format {fmt!r}: use one of {', '.join(FORMATS)}, jsbsim-aircraft")
    from analysis.aero import export_jsbsim, export_tables
    from analysis.jobs.aero import load_database

    cat = open_catalog()
    summary, tables = load_database(cat, aircraft, configuration=configuration, version=version)
    title = f"{summary['aircraft']} {summary['configuration']} v{summary['version']}"
    if fmt == "jsbsim":
        out.write_text(export_jsbsim.aerodynamics_xml(tables, title=title))
    elif fmt == "csv":
        export_tables.write_csv(tables, out)
    elif fmt == "npz":
        export_tables.write_npz(tables, out)
    else:
        with cat.session() as s:
            ac = cat.aircraft(s, aircraft)
            definition = dict(ac.definition or {})
        cfg = next(c for c in definition["configurations"]
                   if c["name"] == summary["configuration"])  # fmt: skip
        import numpy as np

        thrust_max = float(np.max(definition["thrust"]["thrust"]))
        name = summary["aircraft"].replace(" ", "_")
        frame = export_jsbsim.airframe_of(definition["geometry"], cfg)
        export_jsbsim.write_aircraft(out, name, tables, frame, thrust_max)
    typer.echo(f"wrote {out} ({fmt}, {title})")


@app.command()
def validate(
    aircraft: str = typer.Argument(..., help="Aircraft name or id."),
    maneuvers: list[int] = typer.Argument(..., help="Held-out maneuver ids."),
    configuration: str = typer.Option(
        None, "--configuration", "-c", help="Configuration (default: the reference, first)."
    ),
    version: int = typer.Option(None, "--version", help="Database version (default: newest)."),
    as_json: bool = JSON_OPTION,
) -> None:
    """Fly the updated and the predicted model with the measured inputs; TIC per output."""
    from analysis.jobs.aero import validate_database

    res = validate_database(open_catalog(), aircraft, maneuvers, configuration=configuration,
                            version=version)  # fmt: skip
    tics = [{"maneuver": m["maneuver"], "updated": m["updated"]["tic"],
             "predicted": m["predicted"]["tic"]} for m in res["per_maneuver"]]  # fmt: skip
    if as_json:
        print_json({k: v for k, v in res.items() if k != "per_maneuver"} | {"tic": tics})
        return
    for m in tics:
        for o, up in m["updated"].items():
            pr = m["predicted"][o]
            typer.echo(f"maneuver {m['maneuver']} {o:<6} TIC updated {up:.3f}  predicted {pr:.3f}")
    sm = res["summary"]
    up, pr = sm["updated_mean"], sm["predicted_mean"]
    typer.echo(f"mean TIC: updated {up:.3f}, predicted {pr:.3f}")
