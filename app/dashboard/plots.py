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


def stacked(
    rows: int,
    cols: int = 1,
    *,
    widths: Sequence[float] | None = None,
    heights: Sequence[float] | None = None,
    gap: float = 0.03,
    hgap: float = 0.1,
) -> go.Figure:
    """An empty grid of subplots in which each column has *one* x axis (``x``, ``x2``, ...,
    the later ones matching ``x``): zooming or panning one subplot moves all of them, and the
    hover shows one line across every subplot with each trace's value at the cursor
    (``hovermode="x unified"``, ``hoversubplots="axis"``, spike lines). Y axes are numbered row
    by row like make_subplots (``y``, ``y2``, ...); place traces with :func:`cell`."""
    widths = list(widths or [1.0] * cols)
    heights = list(heights or [1.0] * rows)
    usable_w, usable_h = 1.0 - hgap * (cols - 1), 1.0 - gap * (rows - 1)
    spike = {"showspikes": True, "spikemode": "across", "spikesnap": "cursor",
             "spikethickness": 1, "spikedash": "dot", "spikecolor": "#555"}  # fmt: skip
    layout: dict[str, Any] = {}
    x0 = 0.0
    for c in range(cols):
        w = widths[c] / sum(widths) * usable_w
        xaxis = {"domain": [x0, min(x0 + w, 1.0)], "anchor": _y(rows - 1, c, cols), **spike}
        if c:
            xaxis["matches"] = "x"
        layout["xaxis" + ("" if c == 0 else str(c + 1))] = xaxis
        top = 1.0
        for r in range(rows):
            h = heights[r] / sum(heights) * usable_h
            name = _y(r, c, cols)
            layout["yaxis" + name[1:]] = {"domain": [max(top - h, 0.0), top],
                                          "anchor": _x(c)}  # fmt: skip
            top -= h + gap
        x0 += w + hgap
    fig = go.Figure()
    fig.update_layout(hovermode="x unified", hoversubplots="axis", **layout)
    return fig


def _x(c: int) -> str:
    return "x" if c == 0 else f"x{c + 1}"


def _y(r: int, c: int, cols: int) -> str:
    i = r * cols + c + 1
    return "y" if i == 1 else f"y{i}"


def cell(fig: go.Figure, row: int, col: int = 1) -> dict[str, str]:
    """The xaxis/yaxis keywords of a trace in ``row``, ``col`` (1-based) of a stacked figure."""
    cols = sum(1 for k in fig.layout if str(k).startswith("xaxis")) or 1
    return {"xaxis": _x(col - 1), "yaxis": _y(row - 1, col - 1, cols)}


def axis(fig: go.Figure, ref: str) -> Any:
    """The layout axis object of a trace reference such as "y3" or "x"."""
    return fig.layout[ref[0] + "axis" + ref[1:]]


def time_histories(
    series: Mapping[str, Mapping[str, Any]],
    *,
    shading: Sequence[Mapping[str, Any]] = (),
    title: str = "",
) -> go.Figure:
    """One subplot per channel over time [s] on one shared time axis; ``shading`` rows
    (t_start, t_end, type, id) are drawn as bands across the subplots and, in a lane on top,
    as labelled markers whose ``customdata`` is the maneuver id (click one to open it)."""
    names = list(series)
    lane = 1 if shading else 0
    n = max(len(names), 1)
    fig = stacked(n + lane, heights=[0.25] * lane + [1.0] * n)
    for i, name in enumerate(names, start=1):
        s = series[name]
        unit, k = display_unit(s.get("unit", ""))
        ref = cell(fig, i + lane)
        fig.add_trace(
            go.Scatter(x=s["t"], y=np.asarray(s["y"]) * k, mode="lines", name=name, **ref)
        )
        axis(fig, ref["yaxis"]).title.text = f"{name} [{unit}]"
    if lane:
        _maneuver_lane(fig, shading)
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
                 "text": f"#{m.get('id', '')} {m.get('type', '')}", "showarrow": False,
                 "xanchor": "left", "yanchor": "bottom", "font": {"size": 9}}
            )  # fmt: skip
    fig.update_layout(shapes=shapes, annotations=notes)
    fig.layout.xaxis.title.text = "time since record start [s]"
    return _layout(fig, height=max(300, 170 * n + 80 + 50 * lane), title=title)


def _maneuver_lane(fig: go.Figure, shading: Sequence[Mapping[str, Any]]) -> None:
    """The top row of a time-history figure: one marker per maneuver at its middle, a line
    over its time range, hover text with id, type and times; customdata = maneuver id."""
    xs, ys, lx = [], [], []
    for m in shading:
        xs += [m["t_start"], m["t_end"], None]
        ys += [0.0, 0.0, None]
        lx.append(0.5 * (m["t_start"] + m["t_end"]))
    ref = cell(fig, 1)
    fig.add_trace(
        go.Scatter(x=xs, y=ys, mode="lines", line={"color": "orange", "width": 6},
                   name="maneuver spans", hoverinfo="skip", showlegend=False, **ref)
    )  # fmt: skip
    fig.add_trace(
        go.Scatter(
            x=lx,
            y=[0.0] * len(lx),
            mode="markers",
            marker={"symbol": "diamond", "size": 11, "color": "#d95f02"},
            name="maneuver (click to open)",
            customdata=[int(m["id"]) for m in shading],
            text=[f"#{m['id']} {m.get('type', '')}" for m in shading],
            hovertemplate="%{text}<extra></extra>",
            showlegend=False,
            **ref,
        )
    )
    lane = axis(fig, ref["yaxis"])
    lane.update(title_text="maneuvers", showticklabels=False, range=[-1, 1], fixedrange=True,
                showgrid=False, zeroline=False)  # fmt: skip


def overlay(
    histories: Sequence[Mapping[str, Any]], channels: Sequence[str], *, title: str = ""
) -> go.Figure:
    """Maneuvers overlaid: one subplot per channel on one shared time axis, one trace per
    maneuver, time from start; dotted lines at the start and at the end of the longest one."""
    n = max(len(channels), 1)
    fig = stacked(n)
    for i, ch in enumerate(channels, start=1):
        unit = "-"
        ref = cell(fig, i)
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
                    **ref,
                )
            )
        axis(fig, ref["yaxis"]).title.text = f"{ch} [{unit}]"
    ends = [h.get("duration") for h in histories if h.get("duration") is not None]
    lines = [0.0] + ([max(ends)] if ends else [])
    fig.update_layout(
        shapes=[
            {"type": "line", "xref": "x", "yref": "paper", "x0": x, "x1": x, "y0": 0, "y1": 1,
             "line": {"dash": "dot", "color": "grey", "width": 1}}
            for x in lines
        ]
    )  # fmt: skip
    fig.layout.xaxis.title.text = "time since maneuver start [s]"
    return _layout(fig, height=max(300, 170 * n + 80), title=title)


def measured_vs_model(
    t: np.ndarray, pairs: Sequence[Mapping[str, Any]], units: Mapping[str, str]
) -> go.Figure:
    """Per output: measured and model output (left column) and the residual (right column);
    both columns on one linked time axis with a shared hover line."""
    n = max(len(pairs), 1)
    fig = stacked(n, 2, widths=[0.65, 0.35], gap=0.04)
    styles = {
        "measured": ("#1f77b4", "solid", 1),
        "model": ("#d62728", "dash", 1),
        "residual": ("#7f7f7f", "solid", 2),
    }
    for i, p in enumerate(pairs, start=1):
        unit, k = display_unit(units.get(p["output"], ""))
        for key, (colour, dash, col) in styles.items():
            if p.get(key) is None:
                continue
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=np.asarray(p[key]) * k,
                    name=key,
                    mode="lines",
                    line={"color": colour, "dash": dash},
                    legendgroup=key,
                    showlegend=i == 1,
                    **cell(fig, i, col),
                )
            )
        axis(fig, cell(fig, i, 1)["yaxis"]).title.text = f"{p['output']} [{unit}]"
        axis(fig, cell(fig, i, 2)["yaxis"]).title.text = f"residual [{unit}]"
    fig.layout.xaxis.title.text = "time [s]"
    fig.layout.xaxis2.title.text = "time [s]"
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


def coverage(
    df: Any,
    *,
    title: str = "",
    mach_range: tuple[float, float] | None = None,
    altitude_range: tuple[float, float] | None = None,
) -> go.Figure:
    """Test points on altitude [m] × Mach [-], coloured by status; customdata = test point id.
    The ranges, when given, fix the axes (so panels of one campaign compare)."""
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
    fig.update_xaxes(title_text="Mach number [-]", range=mach_range)
    fig.update_yaxes(title_text="pressure altitude [m]", range=altitude_range)
    return _layout(fig, height=360, title=title, clickmode="event+select")


def coverage_grid(
    panels: Sequence[tuple[str, Any]],
    *,
    mach_range: tuple[float, float],
    altitude_range: tuple[float, float],
    columns: int = 3,
) -> dict[str, Any]:
    """Several coverage panels (title, test points) in one figure, ``columns`` per row, every
    panel on the same Mach [-] and altitude [m] ranges; one legend entry per status;
    customdata = test point id (select points in any panel). Built as a plain figure dict
    (plotly's validation of some hundred traces and axes would take a second)."""
    n = max(len(panels), 1)
    ncol = min(columns, n)
    nrow = -(-n // ncol)
    hgap, vgap = 0.06, min(0.5 / nrow, 0.12)
    w, h = (1.0 - hgap * (ncol - 1)) / ncol, (1.0 - vgap * (nrow - 1)) / nrow
    data: list[dict[str, Any]] = []
    layout: dict[str, Any] = {"annotations": []}
    seen: set[str] = set()
    for i, (title, df) in enumerate(panels):
        row, col = divmod(i, ncol)
        k = "" if i == 0 else str(i + 1)
        x0, y1 = col * (w + hgap), 1.0 - row * (h + vgap)
        layout[f"xaxis{k}"] = {"domain": [x0, x0 + w], "anchor": f"y{k}", "range": list(mach_range),
                               "title": {"text": "Mach number [-]", "standoff": 4}}  # fmt: skip
        ytitle = "pressure altitude [m]" if col == 0 else ""
        layout[f"yaxis{k}"] = {"domain": [max(y1 - h, 0.0), y1], "anchor": f"x{k}",
                               "range": list(altitude_range),
                               "title": {"text": ytitle}}  # fmt: skip
        layout["annotations"].append(
            {"text": str(title), "x": x0 + w / 2, "y": y1, "xref": "paper", "yref": "paper",
             "xanchor": "center", "yanchor": "bottom", "showarrow": False, "font": {"size": 11}}
        )  # fmt: skip
        for status, colour in STATUS_COLOURS.items():
            g = df[df["status"] == status]
            if g.empty:
                continue
            data.append(
                {"type": "scatter", "mode": "markers", "name": status, "legendgroup": status,
                 "showlegend": status not in seen, "xaxis": f"x{k}", "yaxis": f"y{k}",
                 "x": g["mach"].tolist(), "y": g["altitude"].tolist(),
                 "customdata": [int(v) for v in g["test_point_id"]],
                 "text": [str(v) for v in g["name"]],
                 "marker": {"size": 12, "color": colour, "symbol": "square"},
                 "hovertemplate": "%{text}<br>Mach %{x:.2f}<br>%{y:.0f} m<extra></extra>"}
            )  # fmt: skip
            seen.add(status)
    layout.update(
        height=260 * nrow + 100, clickmode="event+select",
        margin={"l": 60, "r": 110, "t": 40, "b": 50},
        legend={"orientation": "v", "x": 1.01, "y": 1.0, "yanchor": "top",
                "title": {"text": "status"}},
    )  # fmt: skip
    return {"data": data, "layout": layout}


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
    """Predicted response: one subplot per output on one time axis, angles in deg, speed in
    m/s."""
    names = list(outputs)
    n = max(len(names), 1)
    fig = stacked(n)
    for i, name in enumerate(names, start=1):
        unit, k = response_unit(name)
        ref = cell(fig, i)
        fig.add_trace(
            go.Scatter(x=time, y=np.asarray(outputs[name]) * k, mode="lines", name=name, **ref)
        )
        axis(fig, ref["yaxis"]).title.text = f"Δ{name} [{unit}]"
    fig.layout.xaxis.title.text = "time [s]"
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
