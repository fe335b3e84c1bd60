"""Flights and records: a filterable flight table, a record's channels and checks, and its
time histories (downsampled on the server, detail reloaded for the chosen time window) with the
maneuvers shaded on the time axis."""

from __future__ import annotations

import pandas as pd
import streamlit as st

from app.dashboard import data, export, plots, ui
from app.dashboard.downsample import DEFAULT_POINTS

DEFAULT_CHANNELS = ("alpha", "q", "de", "vtas", "h", "nz", "p", "r", "beta")


def render() -> None:
    ui.run_page("Flights and records", _body)


def _body() -> None:
    opts = data.filter_options()
    wanted_flight, wanted_record = _from_link()
    c1, c2 = st.columns([1, 2])
    aircraft = c1.selectbox("Aircraft", ["(all)", *opts["aircraft"]], key="fl_aircraft")
    text = c2.text_input("Search sortie, crew, notes", key="fl_text")
    flights = data.flights(aircraft=None if aircraft == "(all)" else aircraft, text=text)
    if flights.empty:
        ui.empty("flights", "Ingest a flight first.")
        return
    st.dataframe(flights, hide_index=True, width="stretch")
    labels = {int(r.id): f"{r.id}: {r.aircraft} {r.sortie}" for r in flights.itertuples()}
    ids = list(labels)
    if wanted_flight is not None and wanted_flight not in ids:
        ui.not_found("Flight", wanted_flight, "Showing the first flight.")
    if wanted_flight in ids:
        st.session_state["fl_flight"] = wanted_flight
    elif st.session_state.get("fl_flight") not in ids:
        st.session_state["fl_flight"] = ids[0]
    flight_id = st.selectbox("Flight", ids, format_func=labels.get, key="fl_flight")
    recs = data.records(flight_id)
    if recs.empty:
        ui.set_link("flights", flight=int(flight_id), record=None, t0=None, t1=None)
        st.info("This flight has no records.")
        return
    st.subheader("Records")
    st.dataframe(
        recs[
            [
                "id",
                "source_name",
                "format",
                "version",
                "duration_s",
                "channels",
                "reader",
                "profile",
                "ingested_at",
            ]
        ],
        hide_index=True,
        width="stretch",
    )
    rec_labels = {int(r.id): f"{r.id}: {r.source_name}" for r in recs.itertuples()}
    if wanted_record in rec_labels:
        st.session_state["fl_record"] = wanted_record
    elif st.session_state.get("fl_record") not in rec_labels:
        st.session_state["fl_record"] = next(iter(rec_labels))
    record_id = st.selectbox(
        "Record", list(rec_labels), format_func=rec_labels.get, key="fl_record"
    )
    ui.set_link("flights", flight=int(flight_id), record=int(record_id))
    _record(int(record_id))


def _from_link() -> tuple[int | None, int | None]:
    """The flight and record a link (``?flight=``, ``?record=``) or another page asked for;
    the filters are cleared so that they are in the list."""
    flight = ui.pop_state("open_flight")
    flight = ui.link("flights", "flight") or flight
    record = ui.link("flights", "record")
    if record is not None:
        owner = data.record_flight(int(record))
        if owner is None:
            ui.not_found("Record", record)
            record = None
        elif flight is None:
            flight = owner
    if flight is not None or record is not None:
        st.session_state["fl_aircraft"] = "(all)"
        st.session_state["fl_text"] = ""
    return flight, record


def _record(record_id: int) -> None:
    detail = data.record_detail(record_id)
    tab_plot, tab_ch, tab_chk = st.tabs(["Time histories", "Channels", "Checks"])
    with tab_ch:
        st.dataframe(detail["channel_list"], hide_index=True, width="stretch")
        st.caption("Units are SI as stored; min / max / mean in the channel unit.")
    with tab_chk:
        chk = data.checks(record_id=record_id)
        if chk.empty:
            st.info("No check results for this record.")
        else:
            st.dataframe(chk, hide_index=True, width="stretch")
    with tab_plot:
        _plot(record_id, detail)


def _window(record_id: int) -> tuple[float, float]:
    """The time-window slider [s], set from ``?t0=&t1=`` when a link gives them."""
    t_lo, t_hi = data.record_span(record_id)
    if t_hi <= t_lo:
        t_hi = t_lo + 1.0
    key = f"fl_window_{record_id}"
    a, b = ui.link("flights", "t0", float), ui.link("flights", "t1", float)
    if a is not None or b is not None:
        lo = min(max(a if a is not None else t_lo, t_lo), t_hi)
        hi = min(max(b if b is not None else t_hi, lo), t_hi)
        if (a is not None and a != lo) or (b is not None and b != hi):
            st.info(f"The link's time window is outside the record ({t_lo:.1f}–{t_hi:.1f} s): "
                    f"showing {lo:.1f}–{hi:.1f} s.")  # fmt: skip
        st.session_state[key] = (float(lo), float(hi))
    st.session_state.setdefault(key, (float(t_lo), float(t_hi)))
    window = st.slider(
        "Time window [s] (detail is reloaded for the window)",
        min_value=float(t_lo),
        max_value=float(t_hi),
        key=key,
    )
    full = window[0] <= t_lo and window[1] >= t_hi
    ui.set_link("flights", t0=None if full else window[0], t1=None if full else window[1])
    return window


def _plot(record_id: int, detail: dict) -> None:
    names = [c["name"] for c in detail["channel_list"]]
    if not names or not detail["files"]:
        st.info("This record has no time histories in the store.")
        return
    default = [c for c in DEFAULT_CHANNELS if c in names][:4] or names[:3]
    channels = st.multiselect("Channels", names, default=default, key="fl_channels")
    window = _window(record_id)
    points = st.select_slider(
        "Points per trace",
        [1000, 2000, DEFAULT_POINTS, 8000],
        value=DEFAULT_POINTS,
        key="fl_points",
    )
    if not channels:
        st.info("Choose channels to plot.")
        return
    series = data.time_history(record_id, channels, window[0], window[1], points)
    man = data.record_maneuvers(record_id)
    shade = []
    if not man.empty:
        inside = man[(man["t_end"] >= window[0]) & (man["t_start"] <= window[1])]
        shade = inside[["t_start", "t_end", "type", "id"]].to_dict("records")
    fig = plots.time_histories(series, shading=shade)
    event = st.plotly_chart(
        fig, width="stretch", key="fl_plot", on_select="rerun", selection_mode="points"
    )
    raw = sum(s["n"] for s in series.values())
    shown = sum(len(s["t"]) for s in series.values())
    st.caption(
        f"{shown:,} of {raw:,} samples drawn (min-max downsampling); "
        f"{len(shade)} maneuvers shaded: click a diamond in the top lane to open one."
    )
    st.download_button(
        "CSV of the plotted samples",
        export.series_csv(series, time_title="time since record start [s]"),
        file_name=f"record{record_id}_{window[0]:.0f}-{window[1]:.0f}s.csv",
        mime="text/csv",
        key=f"fl_csv_{record_id}",
    )
    _open_clicked(event)
    if shade:
        with st.expander(f"Maneuvers in the window ({len(shade)})"):
            table = pd.DataFrame(shade)
            table["open"] = [f"maneuvers?maneuver={int(i)}" for i in table["id"]]
            st.dataframe(
                table[["id", "type", "t_start", "t_end", "open"]],
                hide_index=True,
                width="stretch",
                column_config={
                    "t_start": st.column_config.NumberColumn("t_start [s]", format="%.1f"),
                    "t_end": st.column_config.NumberColumn("t_end [s]", format="%.1f"),
                    "open": st.column_config.LinkColumn("link", display_text="open maneuver"),
                },
            )


def _open_clicked(event: object) -> None:
    """A click on a maneuver marker (customdata = its id) opens it on the Maneuvers page."""
    points = list(getattr(getattr(event, "selection", None), "points", []) or [])
    ids = [p.get("customdata") for p in points if isinstance(p.get("customdata"), int | float)]
    if ids and ids != st.session_state.get("fl_clicked"):
        st.session_state["fl_clicked"] = ids
        ui.goto("maneuvers", params={"maneuver": int(ids[0])})
