"""Plotly figures of the dashboard. Every axis has a title with its unit.

Display units: angles in deg, angular rates in deg/s (converted here, said in the axis title);
everything else in SI as stored.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

DEG = 180.0 / np.pi

#: Stored SI unit -> (display unit, factor).
DISPLAY = {"rad": ("deg", DEG), "rad/s": ("deg/s", DEG), "rad/s^2": ("deg/s^2", DEG)}

#: Maneuver bands are labelled with their type only up to this many in view.
MAX_LABELS = 12

STATUS_COLOURS = {
    "planned": "#9e9e9e",
    "flown": "#1f77b4",
    "accepted": "#2ca02c",
    "repeat": "#d62728",
}


def display_unit(unit: str) -> tuple[str, float]:
    """The unit a stored SI unit is shown in, and the factor to apply."""
    return DISPLAY.get(unit, (unit or "-", 1.0))


def _layout(fig: go.Figure, height: int = 420, **kw: Any) -> go.Figure:
    fig.update_layout(
        height=height,
        margin={"l": 60, "r": 20, "t": 40, "b": 50},
        legend={"orientation": "h", "y": -0.18},
        **kw,
    )
    return fig


def time_histories(
    series: Mapping[str, Mapping[str, Any]],
    *,
    shading: Sequence[Mapping[str, Any]] = (),
    title: str = "",
) -> go.Figure:
    """One subplot per channel over time [s]; ``shading`` rows (t_start, t_end, type, id)
    are drawn as bands on the time axis."""
    names = list(series)
    n = max(len(names), 1)
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.03)
    for i, name in enumerate(names, start=1):
        s = series[name]
        unit, k = display_unit(s.get("unit", ""))
        fig.add_trace(
            go.Scatter(x=s["t"], y=np.asarray(s["y"]) * k, mode="lines", name=name),
            row=i,
            col=1,
        )
        fig.update_yaxes(title_text=f"{name} [{unit}]", row=i, col=1)
    # Shapes built in one go: add_vrect per maneuver is very slow on subplot figures.
    shapes, notes = [], []
    label = len(shading) <= MAX_LABELS
    for m in shading:
        shapes.append(
            {
                "type": "rect",
                "xref": "x",
                "yref": "paper",
                "x0": m["t_start"],
                "x1": m["t_end"],
                "y0": 0,
                "y1": 1,
                "fillcolor": "orange",
                "opacity": 0.15,
                "line": {"width": 0},
                "layer": "below",
            }
        )
        if label:
            notes.append(
                {"x": m["t_start"], "y": 1.0, "xref": "x", "yref": "paper",
                 "text": str(m.get("type", "")), "showarrow": False, "xanchor": "left",
                 "yanchor": "bottom", "font": {"size": 9}}
            )  # fmt: skip
    fig.update_layout(shapes=shapes, annotations=notes)
    fig.update_xaxes(title_text="time since record start [s]", row=n, col=1)
    return _layout(fig, height=max(300, 170 * n + 80), title=title)


def overlay(
    histories: Sequence[Mapping[str, Any]], channels: Sequence[str], *, title: str = ""
) -> go.Figure:
    """Maneuvers overlaid: one subplot per channel, one trace per maneuver, time from start;
    dotted lines at the start and at the end of the longest maneuver."""
    n = max(len(channels), 1)
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.03)
    for i, ch in enumerate(channels, start=1):
        unit = "-"
        for h in histories:
            s = h["series"].get(ch)
            if s is None:
                continue
            unit, k = display_unit(s.get("unit", ""))
            fig.add_trace(
                go.Scatter(
                    x=s["t"],
                    y=np.asarray(s["y"]) * k,
                    mode="lines",
                    name=h["label"],
                    legendgroup=h["label"],
                    showlegend=i == 1,
                ),
                row=i,
                col=1,
            )
        fig.update_yaxes(title_text=f"{ch} [{unit}]", row=i, col=1)
    ends = [h.get("duration") for h in histories if h.get("duration") is not None]
    lines = [0.0] + ([max(ends)] if ends else [])
    fig.update_layout(
        shapes=[
            {"type": "line", "xref": "x", "yref": "paper", "x0": x, "x1": x, "y0": 0, "y1": 1,
             "line": {"dash": "dot", "color": "grey", "width": 1}}
            for x in lines
        ]
    )  # fmt: skip
    fig.update_xaxes(title_text="time since maneuver start [s]", row=n, col=1)
    return _layout(fig, height=max(300, 170 * n + 80), title=title)


def measured_vs_model(
    t: np.ndarray, pairs: Sequence[Mapping[str, Any]], units: Mapping[str, str]
) -> go.Figure:
    """Per output: measured and model output (left column) and the residual (right column)."""
    n = max(len(pairs), 1)
    fig = make_subplots(
        rows=n, cols=2, shared_xaxes=True, column_widths=[0.65, 0.35], vertical_spacing=0.04
    )
    for i, p in enumerate(pairs, start=1):
        unit, k = display_unit(units.get(p["output"], ""))
        if p.get("measured") is not None:
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=p["measured"] * k,
                    name="measured",
                    mode="lines",
                    line={"color": "#1f77b4"},
                    showlegend=i == 1,
                ),
                row=i,
                col=1,
            )
        if p.get("model") is not None:
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=p["model"] * k,
                    name="model",
                    mode="lines",
                    line={"color": "#d62728", "dash": "dash"},
                    showlegend=i == 1,
                ),
                row=i,
                col=1,
            )
        if p.get("residual") is not None:
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=p["residual"] * k,
                    name="residual",
                    mode="lines",
                    line={"color": "#7f7f7f"},
                    showlegend=i == 1,
                ),
                row=i,
                col=2,
            )
        fig.update_yaxes(title_text=f"{p['output']} [{unit}]", row=i, col=1)
        fig.update_yaxes(title_text=f"residual [{unit}]", row=i, col=2)
    fig.update_xaxes(title_text="time [s]", row=n, col=1)
    fig.update_xaxes(title_text="time [s]", row=n, col=2)
    return _layout(fig, height=max(300, 200 * n + 80))


def correlation(names: Sequence[str], matrix: np.ndarray) -> go.Figure:
    """Heat map of a parameter correlation matrix (-1..1)."""
    m = np.asarray(matrix, dtype=float)
    fig = go.Figure(
        go.Heatmap(
            z=m,
            x=list(names),
            y=list(names),
            zmin=-1,
            zmax=1,
            colorscale="RdBu_r",
            text=np.round(m, 2),
            texttemplate="%{text}" if len(names) <= 8 else None,
            colorbar={"title": "correlation [-]"},
        )
    )
    fig.update_xaxes(title_text="parameter", dtick=1)
    fig.update_yaxes(title_text="parameter", autorange="reversed", dtick=1)
    return _layout(fig, height=120 + 40 * len(names))


def trend(
    df: Any,
    *,
    x: str,
    x_title: str,
    y_title: str,
    x_factor: float = 1.0,
    predicted: Mapping[str, Any] | None = None,
    faired: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> go.Figure:
    """Estimates against a condition with ±2σ bars, one colour per configuration; the
    predicted data and a faired curve per configuration on top. ``customdata`` holds
    (run id, estimate id)."""
    fig = go.Figure()
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
    colour = {}
    for i, (cfg, g) in enumerate(df.groupby("configuration", sort=True)):
        colour[str(cfg)] = palette[i % len(palette)]
        err = 2.0 * g["std_error"].fillna(0.0)
        fig.add_trace(
            go.Scatter(
                x=g[x] * x_factor,
                y=g["value"],
                error_y={"type": "data", "array": err, "visible": True},
                mode="markers",
                name=str(cfg),
                marker={"color": colour[str(cfg)]},
                customdata=np.stack([g["run_id"], g["estimate_id"]], axis=1),
                hovertemplate="run %{customdata[0]}<br>x=%{x:.3g}<br>%{y:.4g}<extra></extra>",
            )
        )
    if predicted:
        if "constant" in predicted and len(df):
            xs = df[x].dropna() * x_factor
            if len(xs):
                fig.add_trace(
                    go.Scatter(
                        x=[xs.min(), xs.max()],
                        y=[predicted["constant"]] * 2,
                        mode="lines",
                        name="predicted",
                        line={"color": "black", "dash": "dot"},
                    )
                )
        elif "x" in predicted:
            fig.add_trace(
                go.Scatter(
                    x=np.asarray(predicted["x"]) * x_factor,
                    y=predicted["y"],
                    mode="lines",
                    name="predicted",
                    line={"color": "black", "dash": "dot"},
                )
            )
    for cfg, (xs, ys) in (faired or {}).items():
        fig.add_trace(
            go.Scatter(
                x=xs * x_factor,
                y=ys,
                mode="lines",
                name=f"faired {cfg}",
                line={"color": colour.get(cfg, "#444"), "width": 2},
            )
        )
    fig.update_xaxes(title_text=x_title)
    fig.update_yaxes(title_text=y_title)
    return _layout(fig, height=460, dragmode="select", clickmode="event+select")


def polar(
    bands: Sequence[Mapping[str, Any]],
) -> go.Figure:
    """CL–CD points and fitted polars per Mach band with 95 % confidence bands.

    Each band: label, points (CL, CD arrays or None), curve (cl, cd, lo, hi).
    """
    fig = go.Figure()
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]
    for i, b in enumerate(bands):
        col = palette[i % len(palette)]
        pts = b.get("points")
        if pts is not None:
            fig.add_trace(
                go.Scatter(
                    x=pts["CD"],
                    y=pts["CL"],
                    mode="markers",
                    name=f"{b['label']} points",
                    marker={"size": 3, "color": col, "opacity": 0.4},
                    legendgroup=b["label"],
                )
            )
        cl, cd, lo, hi = b["curve"]
        if lo is not None and hi is not None:
            fig.add_trace(
                go.Scatter(
                    x=np.concatenate([lo, hi[::-1]]),
                    y=np.concatenate([cl, cl[::-1]]),
                    fill="toself",
                    fillcolor=col,
                    opacity=0.2,
                    line={"width": 0},
                    name=f"{b['label']} 95 % band",
                    legendgroup=b["label"],
                    hoverinfo="skip",
                )
            )
        fig.add_trace(
            go.Scatter(
                x=cd,
                y=cl,
                mode="lines",
                name=f"{b['label']} fit",
                line={"color": col, "width": 2},
                legendgroup=b["label"],
            )
        )
    fig.update_xaxes(title_text="drag coefficient CD [-]")
    fig.update_yaxes(title_text="lift coefficient CL [-]")
    return _layout(fig, height=520)


def coverage(df: Any, *, title: str = "") -> go.Figure:
    """Test points on altitude [m] × Mach [-], coloured by status; customdata = test point id."""
    fig = go.Figure()
    for status, colour in STATUS_COLOURS.items():
        g = df[df["status"] == status]
        fig.add_trace(
            go.Scatter(
                x=g["mach"],
                y=g["altitude"],
                mode="markers",
                name=f"{status} ({len(g)})",
                marker={"size": 16, "color": colour, "symbol": "square"},
                customdata=g["test_point_id"],
                text=g["name"],
                hovertemplate="%{text}<br>Mach %{x:.2f}<br>%{y:.0f} m<extra></extra>",
            )
        )
    fig.update_xaxes(title_text="Mach number [-]")
    fig.update_yaxes(title_text="pressure altitude [m]")
    return _layout(fig, height=420, title=title, clickmode="event+select")


def design_signal(time: np.ndarray, signals: Mapping[str, np.ndarray]) -> go.Figure:
    """Designed commands [deg or as given] against time [s]."""
    fig = go.Figure()
    for axis, u in signals.items():
        unit, k = ("-", 1.0) if axis == "throttle" else ("deg", DEG)
        fig.add_trace(go.Scatter(x=time, y=np.asarray(u) * k, mode="lines", name=f"{axis}"))
    fig.update_xaxes(title_text="time [s]")
    fig.update_yaxes(title_text="command from trim [deg] (throttle [-])")
    return _layout(fig, height=320)


def design_spectrum(
    omega: np.ndarray,
    energy: Mapping[str, np.ndarray],
    bands: Mapping[str, tuple[float, float]],
    target: float | None = None,
) -> go.Figure:
    """Energy spectrum of each axis (normalised to its peak) with its half-power band."""
    fig = go.Figure()
    for axis, e in energy.items():
        e = np.asarray(e, dtype=float)
        peak = float(np.max(e)) or 1.0
        fig.add_trace(go.Scatter(x=omega, y=e / peak, mode="lines", name=axis))
        lo, hi = bands.get(axis, (None, None))
        if lo is not None and hi is not None:
            fig.add_vrect(x0=lo, x1=hi, fillcolor="green", opacity=0.1, line_width=0)
    if target:
        fig.add_vline(x=target, line_dash="dash", annotation_text="mode ω_n")
    fig.update_xaxes(title_text="frequency ω [rad/s]", type="log")
    fig.update_yaxes(title_text="energy / peak energy [-]")
    return _layout(fig, height=320)


#: Display unit and factor from SI of each predicted-response output (angles in deg).
RESPONSE_UNITS = {"nz": ("-", 1.0), "ny": ("-", 1.0), "vtas": ("m/s", 1.0),
                  "p": ("deg/s", DEG), "q": ("deg/s", DEG), "r": ("deg/s", DEG)}  # fmt: skip


def response_unit(name: str) -> tuple[str, float]:
    """The unit a predicted output is shown in and its factor from SI (other outputs: deg)."""
    return RESPONSE_UNITS.get(name, ("deg", DEG))


def response(time: np.ndarray, outputs: Mapping[str, np.ndarray]) -> go.Figure:
    """Predicted response: one subplot per output, angles in deg, speed in m/s."""
    names = list(outputs)
    n = max(len(names), 1)
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.03)
    for i, name in enumerate(names, start=1):
        unit, k = response_unit(name)
        fig.add_trace(
            go.Scatter(x=time, y=np.asarray(outputs[name]) * k, mode="lines", name=name),
            row=i,
            col=1,
        )
        fig.update_yaxes(title_text=f"Δ{name} [{unit}]", row=i, col=1)
    fig.update_xaxes(title_text="time [s]", row=n, col=1)
    return _layout(fig, height=max(300, 140 * n + 80))


def bias_bars(rows: Sequence[Mapping[str, Any]], columns: int = 4) -> go.Figure:
    """Estimated sensor errors, one small panel each (its own unit) with ±2σ error bars and
    the ideal value (0 for a bias, 1 for a scale factor) as a dotted line."""
    n = max(len(rows), 1)
    ncol = min(columns, n)
    nrow = -(-n // ncol)
    fig = make_subplots(rows=nrow, cols=ncol, horizontal_spacing=0.12, vertical_spacing=0.2)
    for i, r in enumerate(rows):
        row, col = i // ncol + 1, i % ncol + 1
        unit, k = display_unit(r.get("unit", ""))
        se = (r.get("std_error") or 0.0) * k
        ideal = (
            1.0
            if (
                str(r.get("name", "")).lower().startswith(("k_", "scale", "k"))
                or str(r.get("name", "")).endswith("_scale")
            )
            and unit in ("-", "1", "")
            else 0.0
        )
        fig.add_trace(
            go.Scatter(
                x=[r["name"]],
                y=[r["value"] * k],
                mode="markers",
                error_y={"type": "data", "array": [2.0 * se]},
                marker={"size": 10},
                showlegend=False,
                hovertemplate="%{x}: %{y:.4g}<extra></extra>",
            ),
            row=row,
            col=col,
        )
        fig.add_hline(y=ideal, line_dash="dot", line_color="grey", row=row, col=col)
        fig.update_yaxes(title_text=f"{r['name']} [{unit}]", row=row, col=col)
    return _layout(fig, height=220 * nrow + 60)
