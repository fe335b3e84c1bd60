"""Pure helpers of the compatibility view: how a check was made (method, reason, turbulence
estimates), the worst sensor parameter against its limit, a record's checks as one table, and
the reconstructed wind time history with its figure.

Input is what the ingest step stores (``CheckResult.figures`` =
``CompatibilityResult.summary()`` plus ``method``, ``method_reason``, for filter error
``turbulence_sigma`` [m/s], ``turbulence_tau`` [s], ``filter_iterations``; ``error`` when the
check could not run) and its store file (``wind_n_reconstructed`` ... [m/s]). No Streamlit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from .plots import display_unit

METHOD_NAMES = {"output_error": "output error", "filter_error": "filter error"}
WIND_AXES = ("n", "e", "d")
WIND_COLUMNS = tuple(f"wind_{a}_reconstructed" for a in WIND_AXES)
WIND_LABELS = {"n": "wind north", "e": "wind east", "d": "wind down"}
#: Limit checks on sensor parameters (residual RMS and convergence checks are not parameters).
PARAMETER_KINDS = ("bias", "scale")
_RANK = {"pass": 0, "warn": 1, "fail": 2}


def _num(x: Any) -> float | None:
    """A finite float, or None."""
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def method_name(figures: Mapping[str, Any]) -> str:
    """The method in words (``filter error``, ``output error``), ``not recorded`` for checks
    stored before the method was."""
    m = figures.get("method")
    if not m:
        return "not recorded"
    return METHOD_NAMES.get(str(m), str(m))


def turbulence(figures: Mapping[str, Any], v_mean: float | None = None) -> dict[str, float]:
    """The filter-error turbulence estimates: ``sigma`` [m/s], ``tau`` [s], ``iterations``
    and, with the mean true airspeed ``v_mean`` [m/s], the scale length ``length`` = V tau [m].
    Empty for output error."""
    out: dict[str, float] = {}
    sigma, tau = _num(figures.get("turbulence_sigma")), _num(figures.get("turbulence_tau"))
    if sigma is not None:
        out["sigma"] = sigma
    if tau is not None:
        out["tau"] = tau
        if v_mean is not None and math.isfinite(v_mean):
            out["length"] = v_mean * tau
    it = _num(figures.get("filter_iterations"))
    if it is not None:
        out["iterations"] = it
    return out


def worst_parameter(figures: Mapping[str, Any]) -> dict[str, Any] | None:
    """The sensor-parameter limit check (bias or scale) nearest to failing: the most severe
    verdict first, then the largest |value| / limit. None when no parameter was judged.

    Returns name, channel, kind, value and std_error (the checked quantity: bias, or K - 1),
    unit, limit, ratio = |value| / limit, verdict.
    """
    units = {p.get("name"): p.get("unit", "") for p in figures.get("parameters") or []}
    best: tuple[tuple[int, float], dict[str, Any]] | None = None
    for c in figures.get("checks") or []:
        if c.get("kind") not in PARAMETER_KINDS:
            continue
        value, limit = _num(c.get("value")), _num(c.get("limit"))
        if value is None or limit is None or limit <= 0:
            continue
        row = {
            "name": c.get("name"),
            "channel": c.get("channel"),
            "kind": c.get("kind"),
            "value": value,
            "std_error": _num(c.get("std_error")),
            "unit": units.get(c.get("name"), "") if c.get("kind") == "bias" else "-",
            "limit": limit,
            "ratio": abs(value) / limit,
            "verdict": c.get("verdict", ""),
        }
        key = (_RANK.get(row["verdict"], 0), row["ratio"])
        if best is None or key > best[0]:
            best = (key, row)
    return best[1] if best else None


def worst_text(w: Mapping[str, Any] | None) -> str:
    """``alpha_bias 0.66 deg ± 0.09, limit 2.01 deg (33 %)``, in display units."""
    if not w:
        return ""
    unit, k = display_unit(w.get("unit") or "")
    shown = "" if unit == "-" else f" {unit}"
    se = f" ± {w['std_error'] * k:.2g}" if w.get("std_error") is not None else ""
    what = "K − 1 = " if w.get("kind") == "scale" else ""
    return (
        f"{w['name']} {what}{w['value'] * k:.3g}{shown}{se}, limit {w['limit'] * k:.3g}{shown}"
        f" ({100.0 * w['ratio']:.0f} %)"
    )


def record_table(
    checks: pd.DataFrame,
    figures: Mapping[int, Mapping[str, Any]],
    maneuvers: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """One row per compatibility check of a record: check id, maneuver (id and type), time
    range [s], verdict, method, worst parameter against its limit, |value|/limit [%], the
    error text of a check that could not run, and why the method was chosen.

    ``checks``: rows of ``queries.compatibility_checks`` (``id``, ``maneuver_id``,
    ``verdict``); ``figures``: check id -> stored figures; ``maneuvers``: the record's
    maneuvers (``id``, ``type``) for the type column.
    """
    types: dict[int, str] = {}
    if maneuvers is not None and not maneuvers.empty:
        types = {int(i): str(t) for i, t in zip(maneuvers["id"], maneuvers["type"], strict=True)}
    rows = []
    for r in checks.itertuples():
        fig = figures.get(int(r.id), {})
        mid = None if pd.isna(r.maneuver_id) else int(r.maneuver_id)
        w = worst_parameter(fig)
        t0, t1 = _num(fig.get("t_start")), _num(fig.get("t_end"))
        rows.append(
            {
                "check": int(r.id),
                "maneuver": "whole record"
                if mid is None
                else f"{mid} {types.get(mid, '')}".strip(),
                "time [s]": f"{t0:.1f}–{t1:.1f}" if t0 is not None and t1 is not None else "",
                "verdict": r.verdict,
                "method": method_name(fig),
                "why": str(fig.get("method_reason") or ""),
                "worst parameter": worst_text(w),
                "of limit [%]": round(100.0 * w["ratio"], 1) if w else None,
                "error": str(fig.get("error") or ""),
            }
        )
    cols = ["check", "maneuver", "time [s]", "verdict", "method", "worst parameter"]
    return pd.DataFrame(rows, columns=[*cols, "of limit [%]", "error", "why"])


def record_counts(table: pd.DataFrame) -> str:
    """``3 checks: 1 pass, 2 fail; 1 filter error, 2 output error; 1 could not run``."""
    if table.empty:
        return "no compatibility checks"
    verdicts = table["verdict"].value_counts()
    methods = table["method"].value_counts()
    parts = [
        f"{len(table)} check(s): "
        + ", ".join(f"{int(verdicts[v])} {v}" for v in ("pass", "warn", "fail") if v in verdicts),
        ", ".join(f"{int(n)} {m}" for m, n in methods.items()),
    ]
    failed = int((table["error"] != "").sum())
    if failed:
        parts.append(f"{failed} could not run")
    return "; ".join(parts)


def check_label(row: Mapping[str, Any]) -> str:
    """A selectbox label of one ``record_table`` row."""
    return f"{row['check']}: maneuver {row['maneuver']} — {row['verdict']}, {row['method']}"


def without_wind(pairs: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The measured/reconstructed pairs less the wind (reconstructed only, plotted apart)."""
    return [p for p in pairs if p["output"] not in {f"wind_{a}" for a in WIND_AXES}]


def wind_history(frame: pd.DataFrame | None) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
    """Time [s] and the reconstructed wind per NED axis [m/s] of a stored check frame, or None
    when the check stored no wind (output error)."""
    if frame is None:
        return None
    have = {a: c for a, c in zip(WIND_AXES, WIND_COLUMNS, strict=True) if c in frame.columns}
    if not have:
        return None
    t = frame.index.to_numpy(dtype=float)
    return t, {a: frame[c].to_numpy(dtype=float) for a, c in have.items()}


def wind_stats(wind: Mapping[str, np.ndarray]) -> pd.DataFrame:
    """Per axis: mean and standard deviation [m/s] of the reconstructed wind (the deviation is
    the smoothed gust, compare with the estimated intensity sigma)."""
    rows = [
        {
            "axis": WIND_LABELS[a],
            "mean [m/s]": float(np.nanmean(y)),
            "std [m/s]": float(np.nanstd(y)),
        }
        for a, y in wind.items()
    ]
    return pd.DataFrame(rows, columns=["axis", "mean [m/s]", "std [m/s]"])


def wind_figure(t: np.ndarray, wind: Mapping[str, np.ndarray]) -> go.Figure:
    """The reconstructed wind (constant wind plus smoothed gust), one panel per NED axis."""
    axes = [a for a in WIND_AXES if a in wind]
    n = max(len(axes), 1)
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.05)
    for i, a in enumerate(axes, start=1):
        fig.add_trace(
            go.Scatter(x=t, y=wind[a], name=WIND_LABELS[a], mode="lines", showlegend=False),
            row=i,
            col=1,
        )
        fig.update_yaxes(title_text=f"wind_{a} [m/s]", row=i, col=1)
    fig.update_xaxes(title_text="time [s]", row=n, col=1)
    fig.update_layout(height=max(260, 150 * n + 80), margin={"l": 60, "r": 20, "t": 30, "b": 50})
    return fig
