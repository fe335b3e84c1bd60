"""The report's figures, drawn by the dashboard's plot code (``app.dashboard.plots``) from a
report snapshot (``app.report.data``), as Plotly JSON specs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from app.dashboard import plots
from app.dashboard.run_queries import polar_curve

#: Width of every figure [px]: fits an A4 page in portrait at the print scale.
WIDTH = 720

#: Most CL-CD points drawn per polar band (evenly strided; the fit used all of them).
MAX_POINTS = 1500

#: |predicted| below this leaves an estimate out of the ratio plot (table only).
TINY = 1e-9


def spec(fig: Any) -> str:
    """A figure as Plotly JSON at the report's width."""
    fig.update_layout(width=WIDTH, template="plotly_white")
    return str(fig.to_json())


def estimate_ratio_frame(estimates: Sequence[Mapping[str, Any]]) -> tuple[pd.DataFrame, list[str]]:
    """Estimates of one axis as flight/predicted ratios (±SE/|predicted|) at one x slot per
    parameter, runs side by side; the parameter names of the slots."""
    usable = [
        e for e in estimates
        if e["value"] is not None and e["predicted"] is not None and abs(e["predicted"]) > TINY
    ]  # fmt: skip
    names = sorted({e["parameter"] for e in usable})
    runs = sorted({e["run_id"] for e in usable})
    width = 0.6 / max(len(runs), 1)
    rows = []
    for e in usable:
        slot = names.index(e["parameter"]) + (runs.index(e["run_id"]) - (len(runs) - 1) / 2) * width
        pred = abs(e["predicted"])
        se = e["std_error"] / pred if e["std_error"] is not None else np.nan
        rows.append(
            {"slot": slot, "value": e["value"] / e["predicted"], "std_error": se,
             "configuration": f"run {e['run_id']}", "run_id": e["run_id"],
             "estimate_id": e["estimate_id"]}
        )  # fmt: skip
    cols = ["slot", "value", "std_error", "configuration", "run_id", "estimate_id"]
    return pd.DataFrame(rows, columns=cols), names


def estimates_figure(axis: str, estimates: Sequence[Mapping[str, Any]]) -> str | None:
    """Flight estimates over predicted for one axis (1 = the prediction), bars ±2σ."""
    df, names = estimate_ratio_frame(estimates)
    if df.empty:
        return None
    fig = plots.trend(
        df,
        x="slot",
        x_title=f"{axis} derivative",
        y_title="flight / predicted [-] (bars ±2σ)",
        predicted={"constant": 1.0},
    )
    fig.update_xaxes(tickvals=list(range(len(names))), ticktext=names)
    fig.update_layout(dragmode=False, title=f"{axis}: estimates against predicted")
    return spec(fig)


def polar_figure(bands: Sequence[Mapping[str, Any]]) -> str | None:
    """CL-CD points and fitted polars with 95 % bands (``plots.polar``)."""
    drawn = []
    for b in bands:
        if b["cd0"] is None or b["k"] is None:
            continue
        pts = b.get("points")
        if pts is not None:
            step = max(1, len(pts["CL"]) // MAX_POINTS)
            pts = {"CL": np.asarray(pts["CL"])[::step], "CD": np.asarray(pts["CD"])[::step]}
        lo = b.get("cl_min") if b.get("cl_min") is not None else 0.0
        hi = b.get("cl_max") if b.get("cl_max") is not None and b["cl_max"] > lo else 1.2
        if pts is not None and len(pts["CL"]):
            lo, hi = min(lo, float(pts["CL"].min())), max(hi, float(pts["CL"].max()))
        cl = np.linspace(min(lo, 0.0), hi, 60)
        cd, cd_lo, cd_hi = polar_curve(
            b["cd0"], b["k"], cl, cd0_se=b["cd0_se"], k_se=b["k_se"], cov_cd0_k=b["cov_cd0_k"]
        )
        label = f"run {b['run_id']} M {b['mach_low']:.2f}–{b['mach_high']:.2f}"
        drawn.append({"label": label, "points": pts, "curve": (cl, cd, cd_lo, cd_hi)})
    if not drawn:
        return None
    return spec(plots.polar(drawn))


def coverage_figure(campaign: str, rows: Sequence[Mapping[str, Any]]) -> str | None:
    """Test points on altitude × Mach coloured by status (``plots.coverage``)."""
    df = pd.DataFrame(list(rows))
    if df.empty or df["mach"].isna().all():
        return None
    fig = plots.coverage(df, title=f"{campaign}: test points by status")
    fig.update_layout(clickmode="none")
    return spec(fig)
