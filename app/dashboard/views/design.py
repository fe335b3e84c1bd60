"""Input design: a form -> signal, energy spectrum and predicted response (analysis.design);
save the design (linked to a test point) and download it as CSV."""

from __future__ import annotations

from typing import Any

import numpy as np
import streamlit as st

from app.dashboard import data, plots, ui

KINDS = ("3211", "doublet", "pulse", "step", "sweep", "multisine")
SURFACES = {"elevator (de)": "de", "aileron (da)": "da", "rudder (dr)": "dr"}
LONGITUDINAL = ("de",)
#: The design shown before the form is first submitted (SI units).
DEFAULT_PARAMS: dict[str, Any] = {
    "kind": "3211",
    "axes": ["de"],
    "omega_n": 3.0,
    "amplitude": float(np.radians(2.0)),
    "duration": 20.0,
    "rate_limit": None,
    "sample_rate": 50.0,
    "lead": 2.0,
    "trail": 5.0,
}


def render() -> None:
    ui.run_page("Input design", _body, caption="Amplitudes in deg, frequencies in rad/s.")


@st.cache_data(show_spinner=False, max_entries=32)
def build_design(params: dict[str, Any]) -> Any:
    """The analysis.design Design of the form's parameters (SI: rad, rad/s, s, Hz)."""
    from analysis import design as d

    common = {
        "amplitude": params["amplitude"],
        "sample_rate": params["sample_rate"],
        "rate_limit": params["rate_limit"],
        "lead": params["lead"],
        "trail": params["trail"],
    }
    kind, axes, omega = params["kind"], params["axes"], params["omega_n"]
    if kind == "multisine":
        common.pop("amplitude")
        return d.design_multisine(
            axes=axes,
            amplitude=params["amplitude"],
            duration=params["duration"],
            omega_n=omega,
            **common,
        )
    if kind == "sweep":
        return d.design_sweep(axis=axes[0], duration=params["duration"], omega_n=omega, **common)
    if kind == "step":
        common.pop("trail")
        return d.design_step(axis=axes[0], duration=params["duration"], omega_n=omega, **common)
    fn = {"3211": d.design_3211, "doublet": d.design_doublet, "pulse": d.design_pulse}[kind]
    return fn(axis=axes[0], omega_n=omega, **common)


@st.cache_data(show_spinner=False, max_entries=32)
def predict(
    _design: Any, key: tuple, definition: dict, vtas: float, altitude: float, config: str | None
) -> Any:
    """Predicted response of the design on the aircraft's linear models (analysis.design)."""
    from analysis import design as d

    axes = set(_design.axes)
    models = []
    if axes & set(LONGITUDINAL):
        models.append(
            d.model_from_aircraft(
                definition, axis="longitudinal", vtas=vtas, altitude=altitude, configuration=config
            )
        )
    if axes - set(LONGITUDINAL):
        models.append(
            d.model_from_aircraft(
                definition, axis="lateral", vtas=vtas, altitude=altitude, configuration=config
            )
        )
    limits = {"alpha": np.radians(5.0), "beta": np.radians(5.0), "nz": 1.0, "phi": np.radians(45)}
    return d.predict_response(_design, models, limits=limits, trail=5.0)


def _form() -> dict[str, Any]:
    with st.form("ds_form"):
        c1, c2, c3 = st.columns(3)
        kind = c1.selectbox("Input", KINDS, key="ds_kind")
        surfaces = c2.multiselect(
            "Surface(s) (several only for multisine)",
            list(SURFACES),
            default=["elevator (de)"],
            key="ds_axes",
        )
        omega = c3.number_input("Mode ω_n [rad/s]", 0.05, 100.0, 3.0, 0.1, key="ds_omega")
        c1, c2, c3 = st.columns(3)
        amp = c1.number_input("Amplitude [deg]", 0.1, 30.0, 2.0, 0.1, key="ds_amp")
        duration = c2.number_input(
            "Duration [s] (sweep, multisine, step)", 1.0, 300.0, 20.0, 1.0, key="ds_dur"
        )
        rate = c3.number_input(
            "Surface rate limit [deg/s] (0 = none)", 0.0, 500.0, 0.0, 5.0, key="ds_rate"
        )
        c1, c2, c3 = st.columns(3)
        fs = c1.number_input("Sample rate [Hz]", 5.0, 1000.0, 50.0, 5.0, key="ds_fs")
        lead = c2.number_input("Trim before [s]", 0.0, 30.0, 2.0, 0.5, key="ds_lead")
        trail = c3.number_input("Trim after [s]", 0.0, 60.0, 5.0, 0.5, key="ds_trail")
        submitted = st.form_submit_button("Design")
    if submitted:
        axes = [SURFACES[s] for s in surfaces] or ["de"]
        if kind != "multisine":
            axes = axes[:1]
        st.session_state["ds_params"] = {
            "kind": kind,
            "axes": axes,
            "omega_n": float(omega),
            "amplitude": float(np.radians(amp)),
            "duration": float(duration),
            "rate_limit": float(np.radians(rate)) if rate > 0 else None,
            "sample_rate": float(fs),
            "lead": float(lead),
            "trail": float(trail),
        }
    return st.session_state.get("ds_params", DEFAULT_PARAMS)


def _body() -> None:
    params = _form()
    if params is DEFAULT_PARAMS:
        st.caption("Showing the default design; change the form and press Design.")
    design = build_design(params)
    c = st.columns(4)
    c[0].metric("duration [s]", f"{design.duration:.2f}")
    bands = {a: b for a, b in zip(design.axes, design.band, strict=True)}
    lo, hi = design.band[0]
    c[1].metric("half-power band [rad/s]", f"{lo:.2f}–{hi:.2f}")
    c[2].metric("relative peak factor [-]", f"{max(design.peak_factor):.2f}")
    c[3].metric("max surface rate [deg/s]", f"{np.degrees(max(design.max_rate)):.1f}")
    for w in design.warnings:
        st.warning(w)
    signals = {a: design.signals[:, j] for j, a in enumerate(design.axes)}
    left, right = st.columns(2)
    left.plotly_chart(plots.design_signal(design.time, signals), width="stretch", key="ds_sig")
    energy = {a: design.spectrum.energy[:, j] for j, a in enumerate(design.axes)}
    right.plotly_chart(
        plots.design_spectrum(design.spectrum.omega, energy, bands, params["omega_n"]),
        width="stretch",
        key="ds_spec",
    )
    _prediction(design, params)
    _save(design, params)
    _saved()


def _prediction(design: Any, params: dict[str, Any]) -> None:
    st.subheader("Predicted response")
    ac = data.aircraft_list()
    if ac.empty:
        st.info("Add an aircraft (with [predicted] derivatives) to predict the response.")
        return
    c1, c2, c3, c4 = st.columns(4)
    names = {int(r.id): r.name for r in ac.itertuples()}
    ac_id = c1.selectbox("Aircraft", list(names), format_func=names.get, key="ds_ac")
    definition = data.aircraft_definition(int(ac_id))
    configs = [c.get("name") for c in definition.get("configurations", []) if c.get("name")]
    config = c2.selectbox("Configuration", configs or [None], key="ds_cfg")
    vtas = c3.number_input("TAS [m/s]", 20.0, 400.0, 100.0, 5.0, key="ds_vtas")
    alt = c4.number_input("Altitude [m]", 0.0, 15000.0, 3000.0, 100.0, key="ds_alt")
    try:
        resp = predict(design, _key(params), definition, float(vtas), float(alt), config)
    except (KeyError, ValueError) as exc:
        st.warning(f"No prediction for this aircraft: {exc}")
        return
    st.plotly_chart(plots.response(resp.time, dict(resp.outputs)), width="stretch", key="ds_resp")
    peaks = ", ".join(f"{k} {_in_units(k, v)}" for k, v in resp.peak.items())
    st.caption(f"Peak |excursion|: {peaks}")
    for k in resp.exceeded:  # the limit check in the page's units
        st.warning(
            f"predicted |{k}| {_in_units(k, resp.peak[k])} exceeds the limit "
            f"{_in_units(k, resp.limits[k])}"
        )
    for w in resp.warnings:
        if not w.startswith("predicted |"):  # those are the limit checks above, in SI
            st.warning(w)
    if resp.amplitude_scale is not None:
        st.caption(f"Amplitude scale reaching the tightest limit: {resp.amplitude_scale:.2f}")


def _in_units(name: str, value: float) -> str:
    """A predicted output's value in the page's units, with the unit (none for a load factor)."""
    unit, k = plots.response_unit(name)
    return f"{value * k:.3g}" + ("" if unit == "-" else f" {unit}")


def _key(params: dict[str, Any]) -> tuple:
    return tuple(sorted((k, str(v)) for k, v in params.items()))


def _save(design: Any, params: dict[str, Any]) -> None:
    from analysis.design import to_csv

    st.subheader("Save or export")
    csv_text = to_csv(design, units_row=True)
    st.download_button(
        "Download CSV",
        csv_text,
        file_name=f"design_{design.kind}.csv",
        mime="text/csv",
        key="ds_csv",
    )
    tps = data.test_points()
    tp_labels = {0: "(none)"} | {
        int(r.id): f"{r.id}: {r.campaign} / {r.name} ({r.maneuver_type})" for r in tps.itertuples()
    }
    with st.form("ds_save"):
        name = st.text_input(
            "Design name", value=f"{design.kind} ω={params['omega_n']:g}", key="ds_name"
        )
        tp = st.selectbox("Test point", list(tp_labels), format_func=tp_labels.get, key="ds_tp")
        if st.form_submit_button("Save design"):
            d = design.to_dict(include_spectrum=False)
            signal = {"time": d.pop("time"), "signals": d.pop("signals")}
            ac_id = st.session_state.get("ds_ac")
            did = data.save_design(
                name=name,
                kind=design.kind,
                parameters=params,
                metrics=d,
                signal=signal,
                aircraft_id=int(ac_id) if ac_id else None,
                test_point_id=int(tp) or None,
            )
            st.success(f"Design {did} saved" + (f" and linked to test point {tp}." if tp else "."))


def _saved() -> None:
    saved = data.input_designs()
    if not saved.empty:
        st.subheader("Saved designs")
        st.dataframe(saved, hide_index=True, width="stretch")
