"""Data checks: data-quality verdicts, and data-compatibility results (sensor biases and scale
factors with error bars, fit per channel, measured beside reconstructed signals)."""

from __future__ import annotations

import pandas as pd
import streamlit as st

from app.dashboard import compat, compat_joint, data, plots, queries, ui
from ftdb.catalog import CatalogError
from ftdb.vocab import VERDICTS


def render() -> None:
    ui.run_page("Data checks", _body)


def _body() -> None:
    tab_q, tab_c, tab_j = st.tabs(["Quality verdicts", "Compatibility", "Sensor errors (joint)"])
    with tab_q:
        _quality()
    with tab_c:
        _compatibility()
    with tab_j:
        _joint()


def _joint() -> None:
    """Sensor errors of the joint fits per flight, with bounds, and their trend."""
    rows = data.checks(names=[compat_joint.CHECK_NAME], limit=None)
    if rows.empty:
        ui.empty("joint compatibility results", "Run `ftdb records compat --joint`.")
        return
    checks = [data.check_figures(int(i)) for i in rows["id"]]
    recs = data.records()
    record_flight = dict(zip(recs["id"].astype(int), recs["flight_id"], strict=False))
    fl = data.flights()
    flights = {int(r["id"]): (r["sortie"], r.get("date")) for r in fl.to_dict("records")}
    table = compat_joint.sensor_errors(checks, record_flight, flights)
    if table.empty:
        ui.empty("joint estimates", "The joint checks hold no estimates.")
        return
    st.caption(
        "Newest joint result per sensor group and scope key: value ± 1σ (Cramér–Rao with the "
        "input-noise share), angles in deg; limit of |bias| or |K − 1|."
    )
    st.dataframe(table.drop(columns=["order"]), hide_index=True, width="stretch",
                 key="ck_joint_table")  # fmt: skip
    params = list(dict.fromkeys(table["parameter"]))
    chosen = st.selectbox("Trend across flights", params, key="ck_joint_param")
    st.plotly_chart(compat_joint.trend_figure(table, chosen), width="stretch", key="ck_joint_tr")
    st.caption("±2σ bars; dotted: nominal; dashed: the limits.")
    by_id = {int(c["id"]): c for c in checks}
    cid = st.selectbox(
        "Joint result", sorted(by_id, reverse=True), key="ck_joint_check",
        format_func=lambda i: f"{i}: {ui.plain(by_id[i]['message'])}",
    )  # fmt: skip
    fig = by_id[int(cid)]["figures"]
    if fig.get("checks"):
        st.dataframe(pd.DataFrame(fig["checks"]), hide_index=True, width="stretch")
    st.subheader("Each maneuver's share of the information")
    st.dataframe(compat_joint.information_table(fig), width="stretch")
    notes = [*(fig.get("fit") or {}).get("warnings", []), *(fig.get("skipped") or [])]
    if notes:
        with st.expander("Fit notes"):
            st.write("\n".join(f"- {ui.plain(n)}" for n in notes))


def _quality() -> None:
    summary = data.check_verdict_counts()
    if summary.empty:
        ui.empty("check results", "Checks run at ingest.")
        return
    pivot = summary.pivot_table(index="name", columns="verdict", values="n", fill_value=0)
    st.dataframe(pivot, width="stretch")
    c1, c2, c3 = st.columns(3)
    verdicts = c1.multiselect("Verdict", list(VERDICTS), default=["fail", "warn"], key="ck_verdict")
    names = c2.multiselect("Check", data.check_names(), key="ck_names")
    rec = c3.number_input("Record id (0 = all)", min_value=0, value=0, step=1, key="ck_record")
    rows = data.checks(
        record_id=int(rec) or None, verdicts=verdicts or None, names=names or None, limit=2000
    )
    st.caption(f"{len(rows):,} check results (newest first, at most 2000).")
    st.dataframe(rows, hide_index=True, width="stretch")


def _compatibility() -> None:
    comp = data.compatibility_checks()
    comp = comp[comp["name"] != compat_joint.CHECK_NAME] if len(comp) else comp
    if comp.empty:
        ui.empty("compatibility results", "The compatibility check runs at ingest.")
        return
    records = list(dict.fromkeys(int(r) for r in comp["record_id"]))
    names = dict(zip(comp["record_id"].astype(int), comp["record"], strict=False))
    rid = st.selectbox(
        "Record", records, format_func=lambda r: f"{r}: {names.get(r, '')}", key="ck_comp_record"
    )
    mine = comp[comp["record_id"] == rid].sort_values("id").reset_index(drop=True)
    figures = {int(i): data.check_figures(int(i))["figures"] for i in mine["id"]}
    table = compat.record_table(mine, figures, data.record_maneuvers(int(rid)))
    st.subheader("Record summary")
    st.caption(
        compat.record_counts(table) + ". Worst parameter: the sensor bias or scale factor "
        "nearest its limit (most severe verdict first), value ± 1σ, angles in deg."
    )
    st.dataframe(table, hide_index=True, width="stretch", key="ck_comp_table")
    labels = {int(r["check"]): compat.check_label(r) for r in table.to_dict("records")}
    cid = st.selectbox("Compatibility result", list(labels), format_func=labels.get, key="ck_comp")
    res = data.check_figures(int(cid))
    fig = res["figures"]
    st.subheader(f"Check {cid}")
    st.markdown(f"**Verdict: {ui.plain(res['verdict'])}** — {ui.plain(res['message'])}")
    if fig.get("error"):
        st.warning(f"The check could not run: {ui.plain(fig['error'])}")
    frame = _stored_frame(res)
    _method(fig, frame)
    _provenance(fig)
    params = [
        p for p in fig.get("parameters", []) if p.get("channel") and p.get("value") is not None
    ]
    if params:
        st.subheader("Sensor biases and scale factors (±2σ, Cramér–Rao)")
        st.plotly_chart(plots.bias_bars(params), width="stretch", key="ck_bias")
        st.dataframe(pd.DataFrame(params), hide_index=True, width="stretch")
    if fig.get("fits"):
        st.subheader("Fit per output channel")
        st.dataframe(pd.DataFrame(fig["fits"]), hide_index=True, width="stretch")
    if fig.get("checks"):
        st.subheader("Limit checks")
        st.dataframe(pd.DataFrame(fig["checks"]), hide_index=True, width="stretch")
    _signals(res, frame)
    _wind(frame)


def _stored_frame(res: dict) -> pd.DataFrame | CatalogError | None:
    """The check's stored signals, None when none were stored, the error when missing."""
    path = res["figures"].get("store_path") or res["figures"].get("signals_path")
    try:
        return data.run_series(path) if path else None
    except CatalogError as exc:
        return exc


def _method(fig: dict, frame: pd.DataFrame | CatalogError | None) -> None:
    """How the check was made: method, why, and for filter error the turbulence estimates."""
    st.markdown(f"**Method: {compat.method_name(fig)}**")
    if fig.get("method_reason"):
        st.caption(f"Why: {ui.plain(fig['method_reason'])}")
    v_mean = None
    if isinstance(frame, pd.DataFrame) and "vtas" in frame.columns:
        v_mean = float(frame["vtas"].mean())
    turb = compat.turbulence(fig, v_mean)
    if not turb:
        return
    cols = st.columns(4)
    if "sigma" in turb:
        cols[0].metric("Turbulence intensity σ", f"{turb['sigma']:.3g} m/s")
    if "tau" in turb:
        cols[1].metric("Gust time constant τ", f"{turb['tau']:.3g} s")
    if "length" in turb:
        cols[2].metric("Scale length V̄·τ", f"{turb['length']:.0f} m")
    if "iterations" in turb:
        cols[3].metric("Filter iterations", f"{turb['iterations']:.0f}")


def _provenance(fig: dict) -> None:
    """How the check was run: at ingest or on request (free, fixed, settings), its windows."""
    parts = []
    if fig.get("run") == "request":
        parts.append("run on request (`ftdb records compat`)")
        if fig.get("free"):
            parts.append("free: " + ", ".join(fig["free"]))
        if fig.get("fixed"):
            parts.append("fixed: " + ", ".join(f"{k}={v:g}" for k, v in fig["fixed"].items()))
        if fig.get("settings"):
            parts.append(", ".join(f"{k}={v}" for k, v in fig["settings"].items()))
    elif fig.get("run") == "ingest":
        parts.append("run at ingest")
    windows = fig.get("windows") or []
    if len(windows) > 1:
        parts.append(f"{len(windows)} windows over {windows[0][0]:.1f}–{windows[-1][1]:.1f} s")
    if fig.get("warnings"):
        parts.append(f"{len(fig['warnings'])} warning(s) below")
    if parts:
        st.caption("; ".join(parts) + ".")
    if fig.get("warnings"):
        with st.expander("Fit warnings"):
            st.write("\n".join(f"- {ui.plain(w)}" for w in fig["warnings"]))


# Shown first when the stored signals hold them (flow angles, airspeed, attitude).
SHOWN = ("alpha_vane", "alpha", "beta_vane", "beta", "vtas", "phi", "theta")


def _signals(res: dict, frame: pd.DataFrame | CatalogError | None) -> None:
    st.subheader("Measured and reconstructed signals")
    if isinstance(frame, CatalogError):
        st.warning(f"{ui.plain(frame)}; the measured signals are shown alone.")
        _measured_only(res)
        return
    if frame is None:
        st.info(
            "The reconstructed signals of this check were not stored (figures['store_path'] "
            "is empty); the measured signals are shown alone."
        )
        _measured_only(res)
        return
    t, pairs = queries.series_pairs(frame)
    pairs = compat.without_wind(pairs)
    if not pairs:
        st.info("No measured/reconstructed column pairs in the stored signals.")
        return
    outputs = [p["output"] for p in pairs]
    chosen = st.multiselect(
        "Signals", outputs, default=[o for o in outputs if o in SHOWN] or outputs, key="ck_sig_pick"
    )
    pairs = [p for p in pairs if p["output"] in chosen]
    if not pairs:
        st.info("Choose the signals to show.")
        return
    units = {p["output"]: _unit(p["output"]) for p in pairs}
    st.plotly_chart(plots.measured_vs_model(t, pairs, units), width="stretch", key="ck_sig")
    span = f"; {len(t):,} samples, {t[0]:.1f}–{t[-1]:.1f} s of the record" if len(t) else ""
    st.caption(f"Model = reconstructed (sensor errors applied); residual = measured − model{span}.")


def _wind(frame: pd.DataFrame | CatalogError | None) -> None:
    """The filter error's reconstructed wind (constant wind plus smoothed gust), when stored."""
    wind = compat.wind_history(frame if isinstance(frame, pd.DataFrame) else None)
    if wind is None:
        return
    t, series = wind
    st.subheader("Reconstructed wind (north, east, down)")
    st.plotly_chart(compat.wind_figure(t, series), width="stretch", key="ck_wind")
    st.dataframe(compat.wind_stats(series), hide_index=True, width="content")
    st.caption(
        "Constant wind plus the smoothed Gauss–Markov gust of the filter; the standard "
        "deviation per axis is the smoothed gust, at most about the estimated σ."
    )


def _unit(name: str) -> str:
    from ftdb.vocab import CHANNELS_BY_NAME

    base = name.removesuffix("_vane")
    ch = CHANNELS_BY_NAME.get(name) or CHANNELS_BY_NAME.get(base)
    return ch.unit if ch else ""


MEASURED = ("alpha_vane", "alpha", "beta_vane", "beta", "vtas", "phi", "theta")


def _measured_only(res: dict) -> None:
    mid = res.get("maneuver_id")
    if mid is None:
        return
    hist = data.maneuver_histories([int(mid)], list(MEASURED))
    channels = [c for c in MEASURED if hist and c in hist[0]["series"]]
    if channels:
        st.plotly_chart(plots.overlay(hist, channels), width="stretch", key="ck_meas")
