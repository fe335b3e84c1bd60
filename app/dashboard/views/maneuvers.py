"""Maneuvers: the maneuver query as filters, a selectable result table, the selected
maneuvers' time histories overlaid, and label editing (audited by the core)."""

from __future__ import annotations

from typing import Any

import streamlit as st

from app.dashboard import data, export, plots, ui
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
    tp = ui.pop_state("open_test_point")
    if (linked := ui.link("maneuvers", "test_point")) is not None:
        tp = linked
        if int(tp) not in set(data.test_points()["id"].astype(int)):
            ui.not_found("Test point", tp, "Showing all maneuvers.")
            tp = None
    if tp is not None:
        st.session_state["mn_test_point"] = tp
    focus = _focus_from_link()
    filters = filters_from_widgets()
    ui.set_link("maneuvers", test_point=filters.get("test_point"))
    if focus is not None:
        _maneuver(focus)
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
    if focus is None and len(picked) == 1:
        _maneuver(picked[0])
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
            st.download_button(
                "CSV of the plotted samples",
                export.histories_csv(hist, channels),
                file_name="maneuvers_" + "_".join(str(i) for i in plot_ids[:6]) + ".csv",
                mime="text/csv",
                key="mn_csv",
            )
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


def _focus_from_link() -> int | None:
    """The maneuver a link (``?maneuver=ID``) or another page asked for, if it exists."""
    mid = ui.pop_state("open_maneuver")
    mid = ui.link("maneuvers", "maneuver") or mid
    if mid is None:
        return st.session_state.get("mn_focus")
    if data.maneuvers(ids=[int(mid)]).empty:
        ui.not_found("Maneuver", mid)
        st.session_state.pop("mn_focus", None)
        return None
    st.session_state["mn_focus"] = int(mid)
    st.session_state["mn_plot_ids"] = [int(mid)]  # drawn below (when the filters keep it)
    st.session_state["mn_last_pick"] = []
    return int(mid)


def _maneuver(mid: int) -> None:
    """One maneuver: its labels and condition, the runs that used it (links to their
    estimates) and its check results; the URL becomes its permalink."""
    ui.set_link("maneuvers", maneuver=mid)
    row = data.maneuvers(ids=[mid])
    if row.empty:
        return
    r = row.iloc[0]
    c1, c2 = st.columns([5, 1])
    c1.subheader(f"Maneuver {mid}: {ui.plain(r['type'])}")
    if "mn_focus" in st.session_state and c2.button("Close", key="mn_focus_close"):
        st.session_state.pop("mn_focus", None)
        ui.set_link("maneuvers", maneuver=None)
        st.rerun()
    st.caption(
        f"{ui.plain(r['aircraft'])} · sortie {ui.plain(r['sortie'])} · record {r['record_id']} "
        f"· {r['t_start']:.1f}–{r['t_end']:.1f} s · altitude {ui.fmt_num(r['altitude'], 5)} m "
        f"· Mach {ui.fmt_num(r['mach'], 3)} · alpha trim "
        f"{ui.fmt_num((r['alpha_trim'] or 0.0) * ui.DEG, 3)} deg · quality "
        f"{ui.fmt_num(r['quality'], 2)}"
    )
    left, right = st.columns(2)
    with left:
        runs = data.maneuver_runs(mid)
        st.markdown(f"**Analysis runs on this maneuver** ({len(runs)})")
        if runs.empty:
            st.caption("No run used this maneuver yet.")
        else:
            runs = runs.assign(open=[f"estimates?run={int(i)}" for i in runs["id"]])
            cols = ["id", "open", "kind", "method", "model", "status", "review", "started_at"]
            st.dataframe(
                runs[cols], hide_index=True, width="stretch",
                column_config={"open": st.column_config.LinkColumn(
                    "link", display_text="open run")},
            )  # fmt: skip
            c1, c2 = st.columns([2, 1], vertical_alignment="bottom")
            rid = c1.selectbox("Run", list(runs["id"]), key=f"mn_run_{mid}")
            if c2.button("Open the run", key=f"mn_run_open_{mid}"):
                ui.goto("estimates", params={"run": int(rid)}, open_run=int(rid))
    with right:
        chk = data.checks(maneuver_id=mid)
        st.markdown(f"**Checks of this maneuver** ({len(chk)})")
        if chk.empty:
            st.caption("No check result names this maneuver.")
        else:
            cols = ["id", "name", "channel", "verdict", "message", "created_at"]
            st.dataframe(chk[cols], hide_index=True, width="stretch")
