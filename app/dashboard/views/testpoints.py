"""Test points: the coverage matrix (altitude × Mach per configuration and maneuver type)
coloured planned / flown / accepted / repeat; click through to the matched maneuvers."""

from __future__ import annotations

import pandas as pd
import streamlit as st

from app.dashboard import data, plots, ui

MAX_PANELS = 24
PANEL_COLUMNS = 3
TABLE_UNITS = {
    "altitude": st.column_config.NumberColumn("altitude [m]", format="%.0f"),
    "mach": st.column_config.NumberColumn("Mach [-]", format="%.3f"),
    "vcas": st.column_config.NumberColumn("CAS [m/s]", format="%.1f"),
    "best_quality": st.column_config.NumberColumn("best quality [0-1]", format="%.2f"),
}


def render() -> None:
    ui.run_page("Test points", _body, caption="Status from ftdb.testpoints.coverage.")


def _body() -> None:
    camps = data.campaigns()
    if camps.empty:
        ui.empty("campaigns", "Import a test matrix with `ftdb testpoints import`.")
        return
    labels = {
        int(r.id): f"{r.name} ({r.aircraft}, {r.test_points} points)" for r in camps.itertuples()
    }
    wanted_tp = ui.link("testpoints", "test_point")
    wanted_camp = ui.link("testpoints", "campaign")
    if wanted_tp is not None:
        tps = data.test_points()
        hit = tps[tps["id"] == wanted_tp]
        if hit.empty:
            ui.not_found("Test point", wanted_tp)
            wanted_tp = None
        else:
            wanted_camp = int(hit["campaign_id"].iloc[0])
            st.session_state["tp_config"] = "(all)"
            st.session_state["tp_type"] = "(all)"
    if wanted_camp is not None and wanted_camp not in labels:
        ui.not_found("Campaign", wanted_camp, "Showing the first campaign.")
    elif wanted_camp is not None:
        st.session_state["tp_campaign"] = wanted_camp
    c1, c2, c3 = st.columns(3)
    camp = c1.selectbox("Campaign", list(labels), format_func=labels.get, key="tp_campaign")
    cov = data.coverage(int(camp))
    ranges = _ranges(cov)
    if cov.empty:
        st.info("This campaign has no test points.")
        return
    configs = sorted(cov["config_label"].unique())
    types = sorted(cov["maneuver_type"].unique())
    config = c2.selectbox("Configuration", ["(all)", *configs], key="tp_config")
    mtype = c3.selectbox("Maneuver type", ["(all)", *types], key="tp_type")
    sub = cov
    if config != "(all)":
        sub = sub[sub["config_label"] == config]
    if mtype != "(all)":
        sub = sub[sub["maneuver_type"] == mtype]
    counts = sub["status"].value_counts()
    cols = st.columns(4)
    for col, status in zip(cols, plots.STATUS_COLOURS, strict=True):
        col.metric(status, int(counts.get(status, 0)))
    panels = [
        (c, t) for c in configs for t in types if config in ("(all)", c) and mtype in ("(all)", t)
    ]
    panels = [
        (c, t)
        for c, t in panels
        if ((sub["config_label"] == c) & (sub["maneuver_type"] == t)).any()
    ]
    if len(panels) > MAX_PANELS:
        st.caption(
            f"{len(panels)} configuration × maneuver-type panels; the first {MAX_PANELS} are "
            "drawn. Choose a configuration or maneuver type to see the others."
        )
        panels = panels[:MAX_PANELS]
    picked: list[int] = []
    if panels:
        grid = [(f"{t} — {c}", sub[(sub["config_label"] == c) & (sub["maneuver_type"] == t)])
                for c, t in panels]  # fmt: skip
        event = st.plotly_chart(
            plots.coverage_grid(grid, columns=PANEL_COLUMNS, **ranges),
            width="stretch",
            key="tp_plot",
            on_select="rerun",
            selection_mode=("points", "box"),
        )
        points = list(getattr(getattr(event, "selection", None), "points", []) or [])
        picked = [int(p["customdata"]) for p in points if p.get("customdata") is not None]
    st.caption("Every panel has the same axes: the campaign's Mach and altitude span.")
    st.subheader("Test points")
    table = sub if not picked else sub[sub["test_point_id"].isin(picked)]
    st.dataframe(
        table[
            [
                "test_point_id",
                "name",
                "maneuver_type",
                "config_label",
                "altitude",
                "mach",
                "vcas",
                "status",
                "best_quality",
                "maneuvers",
                "runs",
            ]
        ],
        hide_index=True,
        width="stretch",
        column_config=TABLE_UNITS,
    )
    ids = [int(i) for i in table["test_point_id"]]
    if wanted_tp in ids:
        st.session_state["tp_pick"] = wanted_tp
    elif st.session_state.get("tp_pick") not in ids and ids:
        st.session_state["tp_pick"] = ids[0]
    names = dict(zip(cov["test_point_id"], cov["name"], strict=True))
    c1, c2 = st.columns([3, 1])
    tp = c1.selectbox(
        "Test point", ids, format_func=lambda i: f"{i}: {names.get(i)}", key="tp_pick"
    )
    ui.set_link("testpoints", campaign=int(camp), test_point=None if tp is None else int(tp))
    if c2.button("Show its maneuvers", key="tp_open") and tp is not None:
        ui.goto("maneuvers", params={"test_point": int(tp)}, open_test_point=int(tp))


def _ranges(cov: pd.DataFrame) -> dict[str, tuple[float, float]]:
    """Axis ranges of every panel: the campaign's Mach [-] and altitude [m] span, padded (a
    campaign at one altitude gets ±500 m, not an autoscaled ±1 m)."""
    out = {}
    for col, pad in (("mach", 0.05), ("altitude", 500.0)):
        v = pd.to_numeric(cov[col], errors="coerce").dropna()
        lo, hi = (float(v.min()), float(v.max())) if len(v) else (0.0, 1.0)
        margin = max(pad, 0.08 * (hi - lo))
        out[col] = (max(lo - margin, 0.0) if col == "mach" else lo - margin, hi + margin)
    return {"mach_range": out["mach"], "altitude_range": out["altitude"]}
