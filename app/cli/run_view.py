"""`ftdb runs show` as text: every part of the run's JSON (``ftdb.runs.run_summary``) as a
table or a line: the run, its settings, inputs, estimates, fit quality, iterations and cost,
diagnostics, modes, validation, polar bands, warnings and reviews."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import typer

from app.cli.common import emit, emit_mapping

# result keys shown in their own tables (or in the estimates table) rather than as fields
_OWN_TABLE = {"fit", "validation", "diagnostics", "modes", "warnings", "correlation", "bands",
              "std_errors_plain", "std_errors_corrected", "stepwise", "rejections"}  # fmt: skip
_BAND_COLUMNS = ["mach_lo", "mach_hi", "n_samples", "cl_min", "cl_max", "cd0", "cd0_se", "k",
                 "k_se", "e", "e_se", "ld_max", "cl_ld_max"]  # fmt: skip
HIGH_CORRELATION = 0.9


def compact(value: Any) -> Any:
    """A nested value as one readable text: ``{'s': 21.37, 'cbar': 2.146}`` -> ``s=21.37,
    cbar=2.146``; lists joined; numbers to 4 significant digits. Scalars stay as they are."""
    from app.display.units import significant

    if isinstance(value, float):
        return significant(value) if math.isfinite(value) else str(value)
    if isinstance(value, Mapping):
        if value and all(isinstance(v, Mapping) for v in value.values()):
            return "; ".join(f"{k}: {compact(v)}" for k, v in value.items())
        return ", ".join(f"{k}={compact(v)}" for k, v in value.items()) or "none"
    if isinstance(value, list | tuple):
        return ", ".join(str(compact(v)) for v in value) or "none"
    return value


def _per_output(section: Mapping[str, Any]) -> list[dict[str, Any]]:
    """{maneuver: {metric: {output: value}}} -> one row per maneuver and output."""
    rows = []
    for man, metrics in section.items():
        outputs = dict.fromkeys(o for m in metrics.values() if isinstance(m, Mapping) for o in m)
        for out in outputs:
            row: dict[str, Any] = {"maneuver": man, "output": out}
            for metric, per in metrics.items():
                if isinstance(per, Mapping):
                    row[metric] = per.get(out)
            rows.append(row)
    return rows


def _modes(modes: Mapping[str, Any]) -> None:
    rows = [{"mode": k, **v} for k, v in modes.items() if isinstance(v, Mapping) and k != "levels"]
    if rows:
        emit(rows, False, title="modes")
    rest = {k: compact(v) for k, v in modes.items() if not isinstance(v, Mapping) or k == "levels"}
    if rest:
        typer.echo("modes: " + ", ".join(f"{k} {v}" for k, v in rest.items()))


def _correlations(corr: Mapping[str, Any]) -> None:
    names, matrix = corr.get("names") or [], corr.get("matrix") or []
    pairs = [
        f"{names[i]}-{names[j]} {matrix[i][j]:.2f}"
        for i in range(len(names))
        for j in range(i + 1, len(names))
        if matrix[i][j] is not None and abs(matrix[i][j]) > HIGH_CORRELATION
    ]
    typer.echo(f"correlations above {HIGH_CORRELATION}: " + (", ".join(pairs) or "none"))


def show_run(data: Mapping[str, Any]) -> None:
    """Print the run ``data`` (``run_summary``) as tables and lines."""
    rid = data.get("id")
    own = ("parameters", "inputs", "estimates", "result", "reviews")
    emit_mapping({k: v for k, v in data.items() if k not in own}, False, title=f"run {rid}")
    params = data.get("parameters") or {}
    if params:
        emit_mapping({k: compact(v) for k, v in params.items()}, False, title="settings")
    emit(data.get("inputs") or [], False, title="inputs")
    result = data.get("result") or {}
    rows = [{**e, "se_plain (CRB)": e.get("std_error_plain"),
             "se_corrected": e.get("std_error_corrected")}
            for e in data.get("estimates") or []]  # fmt: skip
    cols = ["parameter", "value", "std_error", "std_error_is", "se_plain (CRB)", "se_corrected",
            "unit"]  # fmt: skip
    if any(e.get("maneuver_id") is not None for e in rows):
        cols.insert(1, "maneuver_id")
    emit(rows, False, cols, "estimates (std_error: the reported bound, std_error_is)")
    if result.get("bands"):
        emit(result["bands"], False, _BAND_COLUMNS, "polar bands")
    if result.get("rejections"):
        emit_mapping({k: compact(v) for k, v in result["rejections"].items()}, False,
                     title="rejected samples")  # fmt: skip
    if result.get("fit"):
        emit(_per_output(result["fit"]), False, title="fit quality")
    if result.get("validation"):
        emit(_per_output(result["validation"]), False, title="validation (held-out maneuvers)")
    for eq, info in (result.get("stepwise") or {}).items():
        typer.echo(f"stepwise {eq}: {compact(info)}")
    rest = {k: compact(v) for k, v in result.items() if k not in _OWN_TABLE}
    if rest:
        emit_mapping(rest, False, title="result")
    if result.get("correlation"):
        _correlations(result["correlation"])
    checks = (result.get("diagnostics") or {}).get("checks") or {}
    if checks:
        emit([{"check": k, **c} for k, c in checks.items()], False,
             ["check", "status", "reason"], "fit diagnostics")  # fmt: skip
    if result.get("modes"):
        _modes(result["modes"])
    for w in result.get("warnings") or []:
        typer.echo(f"warning: {w}")
    reviews_cols = ["id", "verdict", "applies_to", "reviewer", "created_at", "comment"]
    emit(data.get("reviews") or [], False, reviews_cols, "reviews")
