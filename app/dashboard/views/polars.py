"""Drag polars: CL–CD points and the fitted polar of each Mach band with 95 % confidence
bands; a table of CD0, k, Oswald e and (L/D)max."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import streamlit as st

from app.dashboard import data, plots, queries, ui

TABLE = [
    "id",
    "run_id",
    "aircraft",
    "mach_low",
    "mach_high",
    "mach_mean",
    "cd0",
    "cd0_se",
    "k",
    "k_se",
    "oswald_e",
    "ld_max",
    "cl_ld_max",
    "n_points",
]


def render() -> None:
    ui.run_page("Drag polars", _body, caption="CD = CD0 + k CL²; bands are 95 % confidence.")


def _cl_span(details: dict[str, Any], pts: pd.DataFrame | None) -> tuple[float, float]:
    """The CL range a band's curve is drawn over: the fit's, else its points', else 0–1.2."""
    lo, hi = details.get("cl_min"), details.get("cl_max")
    if pts is not None and len(pts):
        lo = float(pts["CL"].min()) if lo is None else lo
        hi = float(pts["CL"].max()) if hi is None else hi
    lo = 0.0 if lo is None or not np.isfinite(lo) else float(lo)
    hi = 1.2 if hi is None or not np.isfinite(hi) or hi <= lo else float(hi)
    return lo, hi


def _body() -> None:
    df = data.polars()
    if df.empty:
        ui.empty("drag polars", "Run `ftdb analyze polar`.")
        return
    if (wanted := ui.link("polars", "run")) is not None:
        hit = df[df["run_id"] == wanted]
        if hit.empty:
            ui.not_found("Polar run", wanted, "Showing the newest polar run.")
        else:
            st.session_state["dp_ac"] = hit["aircraft"].iloc[0]
            st.session_state["dp_run"] = int(wanted)
    c1, c2 = st.columns(2)
    aircraft = c1.selectbox("Aircraft", sorted(df["aircraft"].dropna().unique()), key="dp_ac")
    sub = df[df["aircraft"] == aircraft]
    runs = sorted(int(r) for r in sub["run_id"].unique())
    method = dict(zip(sub["run_id"], sub["method"], strict=True))
    if st.session_state.get("dp_run") not in runs:
        st.session_state["dp_run"] = runs[-1]
    run = c2.selectbox(
        "Polar run",
        runs,
        format_func=lambda i: f"{i}: {method.get(i) or '?'}",
        key="dp_run",
    )
    ui.set_link("polars", run=int(run))
    sub = sub[sub["run_id"] == run]
    show_points = st.toggle("Show CL–CD points", value=True, key="dp_points")
    bands = []
    for r in sub.itertuples():
        pts = (
            data.polar_points(r.points_path, band=int(r.band), mach_range=(r.mach_low, r.mach_high))
            if show_points
            else None
        )
        details = r.details or {}
        cl_lo, cl_hi = _cl_span(details, pts)
        cl = np.linspace(min(cl_lo, 0.0), cl_hi, 60)
        cd, lo, hi = queries.polar_curve(
            r.cd0,
            r.k,
            cl,
            cd0_se=r.cd0_se,
            k_se=r.k_se,
            cov_cd0_k=float(details.get("cov_cd0_k", 0.0) or 0.0),
        )
        bands.append(
            {
                "label": f"M {r.mach_low:.2f}–{r.mach_high:.2f}",
                "points": pts,
                "curve": (cl, cd, lo, hi),
            }
        )
    st.plotly_chart(plots.polar(bands), width="stretch", key="dp_plot")
    shown = [b["points"].assign(band=b["label"]) for b in bands if b["points"] is not None]
    if shown:
        csv = pd.concat(shown)[["band", "CL", "CD"]].rename(
            columns={"CL": "CL [-]", "CD": "CD [-]"}
        )
        st.download_button(
            "CSV of the plotted points",
            csv.to_csv(index=False, float_format="%.9g"),
            file_name=f"polar_run{run}_points.csv",
            mime="text/csv",
            key="dp_csv",
        )
    st.subheader("Polar figures per Mach band")
    st.dataframe(
        sub[TABLE],
        hide_index=True,
        width="stretch",
        column_config={
            "oswald_e": st.column_config.NumberColumn("Oswald e [-]", format="%.3f"),
            "ld_max": st.column_config.NumberColumn("(L/D)max [-]", format="%.2f"),
            "cd0": st.column_config.NumberColumn("CD0 [-]", format="%.5f"),
            "cd0_se": st.column_config.NumberColumn("σ CD0", format="%.5f"),
            "k": st.column_config.NumberColumn("k [-]", format="%.4f"),
            "k_se": st.column_config.NumberColumn("σ k", format="%.4f"),
        },
    )
