"""Write aircraft definitions as TOML (format in docs/aircraft.md).

A small serialiser for the subset the definition uses: strings, booleans, numbers, (nested)
lists of numbers, tables, nested tables and arrays of tables. Read back with ``tomllib``.
"""

from __future__ import annotations

import json
import math
from typing import Any

from ftdb.sim.aircraft import AircraftModel


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError("TOML definition: non-finite number")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table(v: Any) -> bool:
    return isinstance(v, dict)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps_toml(data: dict[str, Any], *, header: str = "") -> str:
    """TOML text of a dict (scalars first, then tables, then arrays of tables)."""
    lines: list[str] = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []

    def emit(table: dict[str, Any], prefix: str) -> None:
        for k, v in table.items():
            if not _is_table(v) and not _is_table_array(v):
                lines.append(f"{k} = {_value(v)}")
        for k, v in table.items():
            if _is_table(v):
                name = f"{prefix}{k}"
                lines.append("")
                lines.append(f"[{name}]")
                emit(v, name + ".")
        for k, v in table.items():
            if _is_table_array(v):
                for item in v:
                    lines.append("")
                    lines.append(f"[[{prefix}{k}]]")
                    emit(item, f"{prefix}{k}.")

    emit(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def aircraft_toml(
    aircraft: AircraftModel, sensor_positions: dict[str, tuple[float, float, float]] | None = None
) -> str:
    """The aircraft definition file text of a demo aircraft; ``sensor_positions`` (sensor ->
    [x, y, z] m, body axes from the CG; names as in a channel profile's ``[positions]``)
    become its ``[sensor_positions]`` table."""
    header = (
        f"ftdb aircraft definition: {aircraft.name} (written by ftdb.sim; docs/aircraft.md)\n"
        f"Sources: {aircraft.sources}\n"
        "[predicted] = the 'wind-tunnel' database: simulation truth perturbed a few percent"
    )
    definition = aircraft.to_definition()
    if sensor_positions:
        definition["sensor_positions"] = {k: list(v) for k, v in sensor_positions.items()}
    return dumps_toml(definition, header=header)
