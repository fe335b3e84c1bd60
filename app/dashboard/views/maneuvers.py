"""Maneuvers: the maneuver query as filters, a selectable result table, the selected
maneuvers' time histories overlaid, and label editing (audited by the core)."""

from __future__ import annotations

from typing import Any

import streamlit as st

from app.dashboard import data, plots, ui
from ftdb.vocab import AXES, INPUT_TYPES, MANEUVER_TYPES

MAX_ROWS = 1000
MACH_RANGE = (0.0, 2.0)
ALT_RANGE = (0.0, 20000.0)  # m
SHOW = [
    "id",
    "aircraft",
    "sortie",
    "record_id",
    "type",
    "input_type",
    "axis",
    "configuration",
    "t_start",
    "t_end",
    "altitude",
    "mach",
    "vcas",
    "alpha_trim",
    "quality",
    "source",
    "test_point_id",
    "runs",
]


def render() -> None:
    ui.run_page("Maneuvers", _body, caption="Units: altitude m, CAS m/s, alpha deg, times s.")


def filters_from_widgets() -> dict[str, Any]:
    """The query keywords of ftdb.query.ManeuverFilter from the filter widgets."""
    opts = data.filter_options()
    tp = st.session_state.get("mn_test_point")
    c1, c2, c3, c4 = st.columns(4)
    types = c1.multiselect("Maneuver type", opts["types"] or list(MANEUVER_TYPES), key="mn_types")
    aircraft = c2.selectbox("Aircraft", ["(any)", *opts["aircraft"]], key="mn_aircraft")
    sortie = c3.selectbox("Flight (sortie)", ["(any)", *opts["sorties"]], key="mn_sortie")
    config = c4.selectbox("Configuration", ["(any)", *opts["configurations"]], key="mn_config")
    c1, c2, c3, c4 = st.columns(4)
    mach = c1.slider("Mach [-]", *MACH_RANGE, value=MACH_RANGE, step=0.01, key="mn_mach")
    alt = c2.slider("Altitude [m]", *ALT_RANGE, value=ALT_RANGE, step=100.0, key="mn_alt")
    quality = c3.slider("Minimum quality [0-1]", 0.0, 1.0, 0.0, 0.05, key="mn_quality")
    source = c4.selectbox("Labelled by", ["(any)", *opts["sources"]], key="mn_source")
    filters: dict[str, Any] = {"limit": MAX_ROWS}
    if types:
        filters["type"] = list(types)
    if aircraft != "(any)":
        filters["aircraft"] = aircraft
    if sortie != "(any)":
        filters["flight"] = sortie
    if config != "(any)":
        filters["config"] = {"name": config}
    conditions = {}
    if tuple(mach) != MACH_RANGE:
        conditions["mach"] = (float(mach[0]), float(mach[1]))
    if tuple(alt) != ALT_RANGE:
        conditions["altitude"] = (float(alt[0]), float(alt[1]))
    if conditions:
        filters["conditions"] = conditions
    if quality > 0:
        filters["quality"] = (float(quality), None)
    if source != "(any)":
        filters["source"] = source
    if tp is not None:
        filters["test_point"] = int(tp)
    return filters


def _body() -> None:
    if (tp := ui.pop_state("open_test_point")) is not None:
        st.session_state["mn_test_point"] = tp
    filters = filters_from_widgets()
    if "test_point" in filters:
        c1, c2 = st.columns([4, 1])
        c1.info(f"Showing maneuvers matched to test point {filters['test_point']}.")
        if c2.button("Clear test point", key="mn_clear_tp"):
            st.session_state.pop("mn_test_point", None)
            st.rerun()
    df = data.maneuvers(**filters)
    total = len(df) if len(df) < MAX_ROWS else data.count_maneuvers(**filters)
    st.caption(
        f"{total:,} maneuver(s) match" + (f"; first {MAX_ROWS} shown" if total > MAX_ROWS else "")
    )
    if df.empty:
        st.info("No maneuver matches these filters.")
        return
    view = df[[c for c in SHOW if c in df.columns]].copy()
    if "alpha_trim" in view:
        view["alpha_trim"] = view["alpha_trim"] * ui.DEG
    event = st.dataframe(
        view,
        hide_index=True,
        width="stretch",
        on_select="rerun",
        selection_mode="multi-row",
        key="mn_table",
        column_config={
            "quality": st.column_config.ProgressColumn(min_value=0, max_value=1, format="%.2f"),
            "t_start": st.column_config.NumberColumn("t_start [s]", format="%.1f"),
            "t_end": st.column_config.NumberColumn("t_end [s]", format="%.1f"),
            "altitude": st.column_config.NumberColumn("altitude [m]", format="%.0f"),
            "mach": st.column_config.NumberColumn("Mach", format="%.3f"),
            "vcas": st.column_config.NumberColumn("CAS [m/s]", format="%.1f"),
            "alpha_trim": st.column_config.NumberColumn("alpha trim [deg]", format="%.2f"),
        },
    )
    rows = list(getattr(getattr(event, "selection", None), "rows", []) or [])
    ids = [int(i) for i in df["id"]]
    picked = [ids[r] for r in rows if r < len(ids)]
    if picked != st.session_state.get("mn_last_pick"):
        st.session_state["mn_last_pick"] = picked
        st.session_state["mn_plot_ids"] = picked
    current = [i for i in st.session_state.get("mn_plot_ids", []) if i in ids]
    st.session_state["mn_plot_ids"] = current
    st.subheader("Time histories")
    plot_ids = st.multiselect(
        "Maneuvers to overlay (select rows in the table, or pick here)",
        ids,
        key="mn_plot_ids",
        max_selections=12,
    )
    if plot_ids:
        recs = data.maneuver_record_ids(plot_ids)
        names = data.channel_names(recs)
        default = [c for c in ("alpha", "q", "de", "nz", "beta", "p", "r") if c in names][:3]
        channels = st.multiselect("Channels", names, default=default, key="mn_channels")
        if channels:
            hist = data.maneuver_histories(plot_ids, channels)
            st.plotly_chart(plots.overlay(hist, channels), width="stretch", key="mn_overlay")
    else:
        st.info("Select maneuvers to see their time histories.")
    _edit_labels(df, plot_ids or ids[:1])


def _edit_labels(df: Any, candidates: list[int]) -> None:
    st.subheader("Edit labels")
    mid = st.selectbox("Maneuver", candidates, key="mn_edit_id")
    if mid is None:
        return
    row = df[df["id"] == mid].iloc[0]
    types = list(MANEUVER_TYPES)
    inputs = list(INPUT_TYPES)
    axes = list(AXES)
    with st.form(f"mn_edit_{mid}"):
        c1, c2, c3 = st.columns(3)
        new_type = c1.selectbox(
            "Type",
            types,
            index=types.index(row["type"]) if row["type"] in types else 0,
            key=f"mn_edit_type_{mid}",
        )
        new_input = c2.selectbox(
            "Input",
            inputs,
            index=inputs.index(row["input_type"]) if row["input_type"] in inputs else 0,
            key=f"mn_edit_input_{mid}",
        )
        new_axis = c3.selectbox(
            "Axis",
            axes,
            index=axes.index(row["axis"]) if row["axis"] in axes else 0,
            key=f"mn_edit_axis_{mid}",
        )
        notes = st.text_input("Notes (optional)", key=f"mn_edit_notes_{mid}")
        if st.form_submit_button("Save labels"):
            changes = data.relabel(
                int(mid),
                type=new_type,
                input_type=new_input,
                axis=new_axis,
                notes=notes or None,
            )
            if changes:
                st.success(
                    f"Maneuver {mid} relabelled: "
                    + ui.plain(", ".join(f"{k} {v[0]} → {v[1]}" for k, v in changes.items()))
                )
            else:
                st.info("Nothing changed.")
