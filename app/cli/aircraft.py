"""`ftdb aircraft`: aircraft definitions (geometry, configurations, thrust table)."""

from __future__ import annotations

from pathlib import Path

import typer

from app.cli.common import JSON_OPTION, emit, emit_mapping, open_catalog, require_files

app = typer.Typer(help="Add, list and show aircraft definitions.")


@app.command("add")
def add(
    files: list[Path] = typer.Argument(..., help="Aircraft definition TOML file(s)."),
    replace: bool = typer.Option(False, "--replace", help="Update an aircraft that exists."),
) -> None:
    """Add aircraft from TOML definition files (see docs/aircraft.md)."""
    require_files(files)
    cat = open_catalog()
    for f in files:
        ac_id = cat.add_aircraft_file(f, replace=replace)
        typer.echo(f"aircraft {ac_id} from {f}")


@app.command("list")
def list_(as_json: bool = JSON_OPTION) -> None:
    """List aircraft with their configurations and flight counts."""
    rows = open_catalog().list_aircraft()
    cols = ["id", "name", "type", "registration", "s_ref_m2", "configurations", "flights"]
    emit(rows, as_json, cols, title="aircraft")


@app.command("show")
def show(
    name: str = typer.Argument(..., help="Aircraft name or id."), as_json: bool = JSON_OPTION
) -> None:
    """Show one aircraft: geometry, configurations (mass kg, inertias kg m^2), thrust table."""
    cat = open_catalog()
    with cat.session() as s:
        ac = cat.aircraft(s, name)
        data = {
            "id": ac.id,
            "name": ac.name,
            "type": ac.type,
            "registration": ac.registration,
            "hq_class": ac.hq_class,
            "s_ref_m2": ac.s_ref,
            "b_ref_m": ac.b_ref,
            "c_ref_m": ac.c_ref,
            "sign_convention": ac.sign_convention,
            "thrust_uncertainty": ac.thrust.get("uncertainty"),
            "configurations": [
                {
                    "name": c.name,
                    "flaps_deg": c.flaps_deg,
                    "gear": c.gear,
                    "speed_brake": c.speed_brake,
                    "stores": c.stores,
                    "control_law": c.control_law,
                    "mass_kg": c.mass,
                    "cg_mac": c.cg_mac,
                    "ix": c.ix,
                    "iy": c.iy,
                    "iz": c.iz,
                    "ixz": c.ixz,
                }
                for c in ac.configurations
            ],
            "predicted": ac.predicted,
        }
    emit_mapping(data, as_json, title=f"aircraft {data['name']}")
    if not as_json:
        emit(data["configurations"], False, title="configurations")
