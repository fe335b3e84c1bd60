"""Estimates: one run (parameters with Cramér–Rao bounds and correlations, measured beside model
outputs, residuals, fit metrics, modal characteristics and handling-qualities level, review)
and across runs (a derivative against Mach, alpha or altitude with ±2σ bars, coloured by
configuration, with the predicted data and a faired curve; select points to open their runs)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import streamlit as st

from app.dashboard import data, export, plots, queries, residual_plots, ui
from ftdb.catalog import CatalogError
from ftdb.reviews import MAX_COMMENT, estimate_name

VIEWS = ("One run", "Across runs")
SERIES_VIEWS = ("Time histories", "Residual diagnostics")
MAX_RUNS = 500
X_AXES = {
    "Mach": ("mach", "Mach number [-]", 1.0),
    "alpha": ("alpha_trim", "trim angle of attack [deg]", ui.DEG),
    "altitude": ("altitude", "pressure altitude [m]", 1.0),
}


def render() -> None:
    ui.run_page("Estimates", _body)


def _body() -> None:
    rid = ui.pop_state("open_run")
    if (linked := ui.link("estimates", "run")) is not None:
        rid = linked
    if rid is not None:
        try:
            kind = data.run_detail(int(rid))["kind"]
        except CatalogError:
            ui.not_found("Run", rid, "Showing the newest run.")
        else:
            st.session_state["es_run"] = int(rid)
            st.session_state["es_kind"] = kind
            st.session_state["es_view"] = VIEWS[0]
    st.session_state.setdefault("es_view", VIEWS[0])
    view = st.segmented_control("View", VIEWS, key="es_view")
    if view == VIEWS[1]:
        _across()
    else:
        _one_run()


# -- one run ----------------------------------------------------------------------------------
def _one_run() -> None:
    kinds = data.run_kinds()
    if not kinds:
        ui.empty("analysis runs", "Run `ftdb analyze derivatives`.")
        return
    if st.session_state.get("es_kind") not in kinds:
        st.session_state["es_kind"] = "derivatives" if "derivatives" in kinds else kinds[0]
    kind = st.selectbox("Run kind", kinds, key="es_kind")
    runs = data.runs(kind=kind, limit=MAX_RUNS)
    if runs.empty:
        st.info(f"No {kind} runs.")
        return
    ids = [int(i) for i in runs["id"]]
    labels = {int(r.id): run_label(r) for r in runs.itertuples()}
    # The run in view is kept apart from the widget: a review changes the labels (and so the
    # widget's identity), which must not move the page to another run.
    wanted = st.session_state.get("es_run", st.session_state.get("es_current"))
    if isinstance(wanted, int) and wanted not in ids:
        # An older run opened from the trend view: offer it beside the newest ones.
        ids.insert(0, wanted)
        labels[wanted] = f"{wanted}: (opened from the trend view)"
    st.session_state["es_run"] = wanted if wanted in ids else ids[0]
    if len(runs) >= MAX_RUNS:
        st.caption(f"The newest {MAX_RUNS} runs of this kind; open older ones from the trend.")
    run_id = st.selectbox("Run", ids, format_func=labels.get, key="es_run")
    st.session_state["es_current"] = int(run_id)
    ui.set_link("estimates", run=int(run_id))
    run = data.run_detail(int(run_id))
    _run_header(run)
    est = run["estimates"]
    result = run["result"]
    left, right = st.columns([3, 2])
    with left:
        st.subheader("Parameters")
        if est.empty:
            st.info("This run has no estimates.")
        else:
            st.dataframe(
                _with_bounds(est, result),
                hide_index=True,
                width="stretch",
                column_config={"id": None},
            )
    with right:
        names, corr = _correlation(result, est)
        st.subheader("Correlations")
        if corr is None:
            st.info("No correlation matrix stored with this run.")
        else:
            st.plotly_chart(plots.correlation(names, corr), width="stretch", key="es_corr")
    _diagnostics(result)
    _fit_metrics(result)
    _modes(result)
    _series(run)
    _review_form(run)


def _with_bounds(est: pd.DataFrame, result: dict[str, Any]) -> pd.DataFrame:
    """Estimates with both 1-sigma bounds where the run stored them: plain (Cramer-Rao /
    white residuals) and corrected for coloured residuals; ``std_error`` is the reported one."""
    kind = result.get("std_error_reported")
    out = est.rename(columns={"std_error": f"reported bound (1σ, {kind or 'CR'})",
                              "relative_pct": "reported bound %"})  # fmt: skip
    for key, label in (("std_errors_plain", "plain CR bound (1σ)"),
                       ("std_errors_corrected", "coloured-corrected bound (1σ)")):  # fmt: skip
        values = result.get(key)
        if isinstance(values, dict) and values:
            out[label] = est["parameter"].map(values)
    return out


def _diagnostics(result: dict[str, Any]) -> None:
    """Fit diagnostics (pass / warn with the reason) and a warn run's warnings."""
    checks = (result.get("diagnostics") or {}).get("checks") or {}
    if not checks:
        return
    st.subheader("Fit diagnostics")
    for w in result.get("warnings") or []:
        st.warning(ui.plain(w))
    rows = [{"check": k, "status": c.get("status"), "reason": c.get("reason")}
            for k, c in checks.items()]  # fmt: skip
    st.dataframe(pd.DataFrame(rows), hide_index=True, width="stretch")


def run_label(r: Any) -> str:
    """A run in the run picker: id, model, method, aircraft, status and review status."""
    text = f"{r.id}: {r.model or r.kind} {r.method} ({r.aircraft}) {r.status}"
    return text + (f" — {r.review}" if r.review else "")


def _run_header(run: dict[str, Any]) -> None:
    p = ui.plain
    review = f" · review **{p(run['review'])}**" if run.get("review") else ""
    st.markdown(
        f"**{p(run['kind'])}** run **{run['id']}** · method **{p(run['method'] or '-')}** · "
        f"model **{p(run['model'] or '-')}** · status **{p(run['status'])}**{review} · "
        f"{len(run['inputs'])} maneuver(s)"
    )
    if run["error"]:
        st.error(f"Run failed: {p(run['error'])}")
    st.caption(
        f"aircraft {p(run['aircraft'])} · code {p(run['code_version'] or '?')} · by "
        f"{p(run['created_by'] or '?')} · started {run['started_at']} · "
        f"{ui.fmt_num(run['duration_s'], 3)} s"
    )


def _correlation(result: dict[str, Any], est: pd.DataFrame) -> tuple[list[str], Any]:
    corr = result.get("correlation")
    names = result.get("names")
    if isinstance(corr, dict):
        names, corr = corr.get("names"), corr.get("matrix")
    if corr is None:
        return [], None
    m = np.asarray(corr, dtype=float)
    if names is None or len(names) != m.shape[0]:
        names = list(est["parameter"])[: m.shape[0]]
    return list(names), m


def _fit_metrics(result: dict[str, Any]) -> None:
    st.subheader("Fit metrics")
    fit = dict(result.get("fit") or result.get("fit_metrics") or {})
    validation = result.get("validation")
    if isinstance(validation, dict):
        fit.update({f"{k} (validation)": v for k, v in validation.items()})
    rows = []
    if isinstance(fit, dict):
        for man, metrics in fit.items():
            if not isinstance(metrics, dict):
                rows.append({"maneuver": "all", "output": man, "metric": "value", "value": metrics})
                continue
            for metric, per in metrics.items():
                if isinstance(per, dict):
                    for out, v in per.items():
                        rows.append({"maneuver": man, "output": out, "metric": metric, "value": v})
                else:
                    rows.append({"maneuver": man, "output": "", "metric": metric, "value": per})
    scalars = {k: v for k, v in result.items() if isinstance(v, int | float | bool | str)}
    bands = result.get("bands")
    if isinstance(bands, list) and bands and isinstance(bands[0], dict):
        keys = ["mach_lo", "mach_hi", "n_samples", "cd0", "k", "e", "ld_max", "r2", "rms",
                "se_white_ratio", "thrust_uncertainty"]  # fmt: skip
        table = pd.DataFrame(bands)
        st.dataframe(table[[k for k in keys if k in table]], hide_index=True, width="stretch")
        st.caption("Per Mach band; the polars themselves are on the Drag polars page.")
        if not rows and not scalars:
            return
    if rows:
        df = pd.DataFrame(rows)
        table = df.pivot_table(
            index=["maneuver", "output"], columns="metric", values="value", aggfunc="first"
        )
        st.dataframe(table, width="stretch")
        if "tic" in df["metric"].values:
            st.caption("TIC < 0.3 is usually acceptable (Klein & Morelli 2006, ch. 5).")
    if scalars:
        st.dataframe(pd.DataFrame([scalars]), hide_index=True, width="stretch")
    if not rows and not scalars:
        st.info("No fit metrics stored with this run.")


MODE_COLUMNS = {
    "omega_n": "ω_n [rad/s]",
    "zeta": "ζ [-]",
    "period": "period [s]",
    "time_constant": "time constant [s]",
    "time_to_half": "time to half [s]",
    "time_to_double": "time to double [s]",
    "cap": "CAP [1/(s² g)]",
    "level": "level",
}


def _modes(result: dict[str, Any]) -> None:
    """Modes (ω_n, ζ, ...), MIL-F-8785C levels per criterion and the overall level.

    Layout of the derivatives job (``analysis.modal``): ``modes`` = {mode: {omega_n, zeta,
    ...}, "levels": {criterion: level}, "hq_class", "category", "cap", "n_alpha"} or
    {"error": message}; a top-level ``hq_level`` is shown too.
    """
    modes = result.get("modes") or result.get("modal") or {}
    hq = result.get("hq_level") or result.get("hq")
    if not modes and hq is None:
        return
    st.subheader("Modal characteristics and handling qualities")
    if not isinstance(modes, dict):
        modes = {}
    if modes.get("error"):
        st.warning(f"Modes not computed: {ui.plain(modes['error'])}")
    rows = [
        {"mode": k, **{MODE_COLUMNS[c]: v.get(c) for c in MODE_COLUMNS if c in v}}
        for k, v in modes.items()
        if isinstance(v, dict) and k != "levels"
    ]
    if rows:
        st.dataframe(pd.DataFrame(rows), hide_index=True, width="stretch")
    levels = modes.get("levels") if isinstance(modes.get("levels"), dict) else {}
    info = {k: v for k, v in modes.items() if isinstance(v, int | float | str) and k != "error"}
    c1, c2 = st.columns(2)
    if levels:
        c1.dataframe(
            pd.DataFrame({"criterion": list(levels), "level": list(levels.values())}),
            hide_index=True,
            width="stretch",
        )
        worst = max(int(v) for v in levels.values() if v is not None)
        hq = hq if hq is not None else worst
    if info:
        c2.markdown(
            " · ".join(f"**{ui.plain(k)}** {ui.plain(v) if isinstance(v, str) else ui.fmt_num(v)}"
                       for k, v in info.items())
        )  # fmt: skip
    if hq is not None:
        st.markdown(f"**Handling-qualities level (worst criterion): {hq}**")
    st.caption(
        "MIL-F-8785C levels (1 best); CAP = ω_sp² / (n/α); class and flight-phase category "
        "as given with the aircraft."
    )


def _series(run: dict[str, Any]) -> None:
    st.subheader("Measured and model outputs, residuals")
    if run["kind"] == "polar":
        st.info("A polar run stores CL–CD points: see the Drag polars page.")
        return
    if not run["store_path"]:
        st.info("This run stored no time histories.")
        return
    parts = queries.split_run_series(data.run_series(run["store_path"]))
    label = next(iter(parts))
    if len(parts) > 1:
        label = st.selectbox("Maneuver", list(parts), key=f"es_series_man_{run['id']}")
    t, pairs = queries.series_pairs(parts[label])
    if not pairs:
        st.info("The stored time histories have no measured/model column pairs.")
        return
    units = {p["output"]: _unit(p["output"]) for p in pairs}
    # One of the two drawn at a time (tabs would build and send both figures on every run).
    key = "es_series_view"
    if st.session_state.get(key) not in SERIES_VIEWS:
        st.session_state[key] = SERIES_VIEWS[0]
    shown = st.segmented_control("Show", SERIES_VIEWS, key=key)
    if shown != SERIES_VIEWS[1]:
        st.plotly_chart(plots.measured_vs_model(t, pairs, units), width="stretch", key="es_series")
        if label.endswith("(validation)"):
            st.caption("Held-out maneuver predicted with the estimates (initial states and "
                       "output biases fitted).")  # fmt: skip
        st.download_button(
            "CSV of these time histories",
            export.pairs_csv(t, pairs, units),
            file_name=f"run{run['id']}_{_slug(label)}.csv",
            mime="text/csv",
            key=f"es_series_csv_{run['id']}",
        )
    else:
        fig, diag = residual_plots.figure(t, pairs, units)
        if not diag:
            st.info("No residuals with enough samples to diagnose.")
            return
        st.plotly_chart(fig, width="stretch", key="es_resid")
        st.caption(
            "For white residuals about 5 % of the autocorrelation lags fall outside ±1.96/√N; "
            + "; ".join(f"{k}: {100 * d['outside']:.0f} % of lags outside (N = {d['n']})"
                        for k, d in diag.items())
            + ". Coloured residuals make the plain Cramér–Rao bounds optimistic."
        )  # fmt: skip


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_") or "series"


def _unit(name: str) -> str:
    from ftdb.vocab import CHANNELS_BY_NAME

    ch = CHANNELS_BY_NAME.get(name)
    return ch.unit if ch else ""


def _review_form(run: dict[str, Any]) -> None:
    """Review of the run in view. The form names the run and the target; its widgets are keyed
    on the run and on a counter bumped after each saved review, so every review starts from an
    empty form (no verdict picked, no comment) and nothing carries over to another run."""
    st.subheader("Review")
    if (msg := ui.pop_state("es_saved")) is not None:
        st.success(msg)
    reviews = run["reviews"]
    if not reviews.empty:
        st.dataframe(reviews, hide_index=True, width="stretch", column_config={"id": "review"})
    rid = int(run["id"])
    what = f"run {rid} ({run['kind']}, {run['model'] or run['method'] or '-'}, {run['aircraft']})"
    targets = {0: f"the whole {what}"} | {
        int(r["id"]): f"{estimate_name(r['parameter'], r)} of {what}"
        for r in run["estimates"].to_dict("records")
    }
    n = st.session_state.get(f"es_review_n_{rid}", 0)
    with st.form(f"es_review_{rid}_{n}"):
        st.markdown(f"Reviewing **{ui.plain(what)}** · status **{ui.plain(run['status'])}**")
        c1, c2 = st.columns([1, 2])
        verdict = c1.radio(
            "Verdict", queries.VERDICTS, index=None, horizontal=True, key=f"es_verdict_{rid}_{n}"
        )
        target = c2.selectbox(
            "Applies to", list(targets), format_func=targets.get, key=f"es_target_{rid}_{n}"
        )
        # No max_chars: Streamlit would cut a longer text silently; the core refuses it.
        comment = st.text_area(
            f"Comment (needed to reject or repeat; at most {MAX_COMMENT:,} characters)",
            key=f"es_comment_{rid}_{n}",
        )
        if not st.form_submit_button("Submit review"):
            return
    if verdict is None:
        st.error("Pick a verdict (accepted, rejected or repeat) before submitting.")
        return
    try:
        review_id = data.add_review(rid, verdict, comment, estimate_id=int(target) or None)
    except CatalogError as exc:
        st.error(f"Review not saved: {ui.plain(exc)}")
        return
    st.session_state[f"es_review_n_{rid}"] = n + 1
    st.session_state["es_saved"] = ui.plain(
        f"Review {review_id} saved: {verdict}, {targets[target]}."
    )
    st.rerun()


# -- across runs ------------------------------------------------------------------------------
def _across() -> None:
    params = data.parameters("derivatives") or data.parameters(None)
    if not params:
        ui.empty("estimates", "Run `ftdb analyze derivatives`.")
        return
    c1, c2, c3, c4 = st.columns(4)
    default = params.index("Cma") if "Cma" in params else 0
    parameter = c1.selectbox("Derivative", params, index=default, key="es_param")
    x_key = c2.selectbox("Against", list(X_AXES), key="es_x")
    opts = data.filter_options()
    aircraft = c3.selectbox("Aircraft", ["(all)", *opts["aircraft"]], key="es_ac")
    degree = c4.selectbox(
        "Fairing degree", [0, 1, 2, 3], index=2, key="es_deg", help="0 = no faired curve"
    )
    df = data.estimates_across(
        parameter, kind=None, aircraft=None if aircraft == "(all)" else aircraft
    )
    if df.empty:
        st.info("No estimate of this parameter.")
        return
    col, x_title, factor = X_AXES[x_key]
    df = df[df[col].notna()]
    if df["aircraft"].nunique() > 1:  # one colour and one fairing per aircraft and configuration
        df = df.assign(configuration=df["aircraft"].astype(str) + " / " + df["configuration"])
    unit = df["unit"].iloc[0] if len(df) else ""
    faired = {}
    if degree:
        for cfg, g in df.groupby("configuration", sort=True):
            curve = queries.faired_curve(g[col], g["value"], g["std_error"], degree=degree)
            if curve is not None:
                faired[str(cfg)] = curve
    ac_ids = df["aircraft_id"].dropna().unique()
    predicted = data.predicted_curve(int(ac_ids[0]), parameter, col) if len(ac_ids) == 1 else None
    fig = plots.trend(
        df,
        x=col,
        x_title=x_title,
        y_title=f"{parameter} [{unit}] (bars ±2σ)",
        x_factor=factor,
        predicted=predicted,
        faired=faired,
    )
    event = st.plotly_chart(
        fig,
        width="stretch",
        key="es_trend",
        on_select="rerun",
        selection_mode=("points", "box", "lasso"),
    )
    points = list(getattr(getattr(event, "selection", None), "points", []) or [])
    picked = sorted({int(p["customdata"][0]) for p in points if p.get("customdata")})
    st.caption(f"{len(df)} estimates; select points (click, box or lasso) to open their runs.")
    if picked:
        sel = df[df["run_id"].isin(picked)]
        st.dataframe(
            sel[
                [
                    "run_id",
                    "estimate_id",
                    "value",
                    "std_error",
                    "mach",
                    "altitude",
                    "configuration",
                    "review",
                ]
            ],
            hide_index=True,
            width="stretch",
        )
    run_ids = picked or sorted(int(r) for r in df["run_id"].unique())
    c1, c2 = st.columns([3, 1])
    run = c1.selectbox("Open run", run_ids, key="es_open")
    if c2.button("Open", key="es_open_btn") and run is not None:
        st.session_state["open_run"] = int(run)
        st.rerun()
