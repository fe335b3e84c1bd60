"""Figures of the Aero database page: carpet plot of a coefficient table, flight estimates
with their bounds against the prediction, and proof-of-match overlays. Angles in deg."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

DEG = 180.0 / np.pi
#: Output name -> (display unit, factor) of the overlays.
OUTPUT_UNITS = {
    "alpha": ("deg", DEG),
    "beta": ("deg", DEG),
    "theta": ("deg", DEG),
    "phi": ("deg", DEG),
    "q": ("deg/s", DEG),
    "p": ("deg/s", DEG),
    "r": ("deg/s", DEG),
}


def _axis_label(axis: str) -> tuple[str, float]:
    return {
        "alpha": ("alpha [deg]", DEG),
        "mach": ("Mach [-]", 1.0),
        "altitude": ("altitude [m]", 1.0),
        "qbar": ("qbar [Pa]", 1.0),
    }[axis]


def _with_prediction(fig: go.Figure, x: Sequence[float], prior: float, x_title: str,
                     name: str, height: int) -> go.Figure:  # fmt: skip
    """The prediction as a dashed line over ``x``, axis titles and the page's layout."""
    fig.add_trace(go.Scatter(x=list(x), y=[prior] * len(x), mode="lines", name="predicted",
                             line={"dash": "dash", "color": "grey"}))  # fmt: skip
    fig.update_layout(height=height, margin={"l": 60, "r": 20, "t": 30, "b": 50},
                      xaxis_title=x_title, yaxis_title=f"{name} [per rad]")  # fmt: skip
    return fig


def carpet(
    name: str,
    axes: Sequence[str],
    breakpoints: Sequence[Sequence[float]],
    value: np.ndarray,
    std_error: np.ndarray,
    prior: float,
) -> go.Figure:
    """The table against its first axis, one line (with its 1-sigma band) per breakpoint of
    the second axis; the prediction dashed."""
    xl, xf = _axis_label(axes[0])
    x = np.asarray(breakpoints[0], float) * xf
    fig = go.Figure()
    lines = (
        [(None, value, std_error)]
        if len(axes) == 1
        else [(v, value[:, j], std_error[:, j]) for j, v in enumerate(breakpoints[1])]
    )
    for label, y, se in lines:
        text = name if label is None else f"{axes[1]} {label:g}"
        fig.add_trace(
            go.Scatter(
                x=x,
                y=y,
                mode="lines+markers",
                name=text,
                error_y={"type": "data", "array": se, "visible": True},
            )
        )
    return _with_prediction(fig, [x[0], x[-1]], prior, xl, name, 380)


def flight_vs_predicted(
    name: str, axis: str, points: Sequence[Mapping[str, Any]], prior: float, prior_se: float
) -> go.Figure:
    """Accepted flight estimates with 2-sigma bars (outliers as crosses) against the
    prediction and its 2-sigma band, over one axis."""
    xl, xf = _axis_label(axis)
    fig = go.Figure()
    for outlier, symbol, label in (
        (False, "circle", "flight (used)"),
        (True, "x", "flight (outlier)"),
    ):
        sel = [p for p in points if bool(p.get("outlier")) == outlier]
        if not sel:
            continue
        fig.add_trace(
            go.Scatter(
                x=[p[axis] * xf for p in sel],
                y=[p["estimate"] for p in sel],
                mode="markers",
                name=label,
                marker={"symbol": symbol, "size": 9},
                error_y={"type": "data", "array": [2 * p["std_error"] for p in sel]},
                text=[f"run {p['run_id']}" for p in sel],
            )
        )
    xs = [p[axis] * xf for p in points] or [0.0, 1.0]
    lo, hi = min(xs), max(xs)
    pad = 0.1 * (hi - lo or 1.0)
    xx = [lo - pad, hi + pad]
    fig.add_trace(
        go.Scatter(
            x=xx + xx[::-1],
            y=[prior + 2 * prior_se] * 2 + [prior - 2 * prior_se] * 2,
            fill="toself",
            line={"width": 0},
            fillcolor="rgba(128,128,128,0.2)",
            name="predicted ±2σ",
        )
    )
    return _with_prediction(fig, xx, prior, xl, name, 360)


def proof_of_match(entry: Mapping[str, Any]) -> go.Figure:
    """Measured, updated-model and predicted-model outputs of one held-out maneuver."""
    outs = list(entry["outputs"])
    fig = make_subplots(rows=len(outs), cols=1, shared_xaxes=True, vertical_spacing=0.04)
    t = entry["updated"]["t"]
    for i, o in enumerate(outs, start=1):
        unit, f = OUTPUT_UNITS.get(o, ("SI", 1.0))
        meas = np.asarray(entry["updated"]["measured"][o], dtype=float) * f
        fig.add_trace(
            go.Scatter(
                x=t,
                y=meas,
                name="measured",
                legendgroup="m",
                showlegend=i == 1,
                line={"color": "black"},
            ),
            row=i,
            col=1,
        )
        for which, colour in (("updated", "#1f77b4"), ("predicted", "#d62728")):
            y = np.asarray(entry[which]["simulated"][o], dtype=float) * f
            tic = entry[which]["tic"][o]
            fig.add_trace(
                go.Scatter(
                    x=entry[which]["t"],
                    y=y,
                    name=which,
                    legendgroup=which,
                    showlegend=i == 1,
                    line={"color": colour, "dash": "dot" if which == "predicted" else "solid"},
                    hovertext="TIC -" if tic is None else f"TIC {tic:.3f}",
                ),
                row=i,
                col=1,
            )
        fig.update_yaxes(title_text=f"Δ{o} [{unit}]", row=i, col=1)
    fig.update_xaxes(title_text="time [s]", row=len(outs), col=1)
    fig.update_layout(height=170 * len(outs) + 60, margin={"l": 60, "r": 20, "t": 30, "b": 50})
    return fig
