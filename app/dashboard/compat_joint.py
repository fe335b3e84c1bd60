"""Pure helpers of the joint compatibility view: sensor errors per flight with their bounds
and their trend across flights.

Input: the ``compatibility_joint`` check results (``check_figures`` dicts: ``figures`` with
``group``, ``scope``, ``key``, ``parameters`` (value, std_error, unit, free, key),
``records``, ``maneuvers``, ``checks``), the flight of each record and the flights' sorties
and dates. No Streamlit.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import pandas as pd
import plotly.graph_objects as go

from .plots import display_unit

CHECK_NAME = "compatibility_joint"
COLUMNS = ["check", "group", "scope", "key", "flights", "order", "parameter", "value",
           "std_error", "unit", "free", "limit", "verdict", "maneuvers"]  # fmt: skip


def _limit(figures: Mapping[str, Any], name: str) -> float | None:
    for c in figures.get("checks") or ():
        if c.get("name") == name and c.get("limit") is not None:
            return float(c["limit"])
    return None


def sensor_errors(
    checks: Iterable[Mapping[str, Any]],
    record_flight: Mapping[int, int | None],
    flights: Mapping[int, tuple[str, Any]],
) -> pd.DataFrame:
    """One row per joint estimate (newest check per group, key and records covered;
    per-maneuver values left out): the flights its value covers (sortie names), their order
    (first flight's date, then id), value and standard error in display units (angles in
    deg), the limit (of |bias| or |K - 1|), the group's verdict and the number of maneuvers."""
    rows = []
    seen: set[tuple[str, str, tuple]] = set()
    for c in sorted(checks, key=lambda c: -int(c["id"])):
        f = c.get("figures") or {}
        group, key = str(f.get("group") or c.get("channel")), str(f.get("key", ""))
        mark = (group, key, tuple(sorted(f.get("records") or ())))
        if f.get("scope") == "maneuver" or mark in seen or not f.get("parameters"):
            continue
        seen.add(mark)
        ids = sorted({fid for r in f.get("records") or () if (fid := record_flight.get(int(r)))})
        names = [str(flights.get(i, (f"flight {i}", None))[0]) for i in ids]
        order = min(((str(flights.get(i, ("", ""))[1] or ""), i) for i in ids), default=("", 0))
        for p in f["parameters"]:
            if p.get("value") is None:
                continue
            unit, k = display_unit(str(p.get("unit", "")))
            se = p.get("std_error")
            rows.append({
                "check": int(c["id"]), "group": group, "scope": f.get("scope"), "key": key,
                "flights": ", ".join(names) or key, "order": order,
                "parameter": p["name"], "value": float(p["value"]) * k,
                "std_error": None if se is None else float(se) * k, "unit": unit,
                "free": bool(p.get("free")),
                "limit": None if (lim := _limit(f, p["name"])) is None else lim * k,
                "verdict": c.get("verdict"), "maneuvers": len(f.get("maneuvers") or ()),
            })  # fmt: skip
    df = pd.DataFrame(rows, columns=COLUMNS)
    return df.sort_values(["parameter", "order"]).reset_index(drop=True) if len(df) else df


def trend_figure(df: pd.DataFrame, parameter: str) -> go.Figure:
    """One parameter across flights: value with ±2σ bars per flight (in flight order), the
    nominal value (0 or 1) dotted and the limits dashed."""
    rows = df[df["parameter"] == parameter].sort_values("order")
    fig = go.Figure()
    scale = parameter.endswith("_scale")
    nominal = 1.0 if scale else 0.0
    fig.add_trace(
        go.Scatter(
            x=rows["flights"], y=rows["value"], mode="markers+lines", name=parameter,
            error_y={"type": "data", "array": (2.0 * rows["std_error"].fillna(0.0)).tolist()},
            hovertemplate="%{x}: %{y:.4g} ± %{error_y.array:.2g} (2σ)<extra></extra>",
        )
    )  # fmt: skip
    fig.add_hline(y=nominal, line_dash="dot", line_color="grey")
    limit = rows["limit"].dropna()
    if len(limit):
        for sign in (-1.0, 1.0):
            fig.add_hline(y=nominal + sign * float(limit.iloc[0]), line_dash="dash",
                          line_color="firebrick")  # fmt: skip
    unit = rows["unit"].iloc[0] if len(rows) else ""
    fig.update_layout(
        height=320, margin={"l": 60, "r": 20, "t": 30, "b": 40}, showlegend=False,
        yaxis_title=f"{parameter} [{unit}]", xaxis_title="flight",
    )  # fmt: skip
    return fig


def information_table(figures: Mapping[str, Any]) -> pd.DataFrame:
    """Each maneuver's share of each parameter's information (rows: maneuvers, columns:
    parameters), from one joint check."""
    shares = {p["name"]: p.get("information") or {} for p in figures.get("parameters") or ()}
    df = pd.DataFrame(shares).fillna(0.0)
    df.index.name = "maneuver"
    return df.sort_index(key=lambda s: pd.to_numeric(s, errors="coerce"))
