"""Aero database: the stored versions of an aircraft configuration's database, each
coefficient's table (grid and carpet plot), the flight estimates with their bounds against
the prediction, and the proof of match (TIC and overlays on held-out maneuvers)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import streamlit as st

from app.dashboard import aero_plots, data, ui


def _list(cat):
    from analysis.jobs.aero import list_databases

    return list_databases(cat)


def _load(cat, aircraft: str, configuration: str, version: int):
    from analysis.jobs.aero import load_database

    return load_database(cat, aircraft, configuration=configuration, version=version)


_databases = data.cached(_list)
_database = data.cached(_load)


def render() -> None:
    ui.run_page(
        "Aero database",
        _body,
        caption="Tables fused from accepted flight estimates "
        "and the prediction (inverse-variance per node); angles in deg.",
    )


def _body() -> None:
    rows = _databases()
    if not rows:
        ui.empty("aero databases", "Accept derivative runs, then run `ftdb aero build AIRCRAFT`.")
        return
    c1, c2, c3 = st.columns(3)
    aircraft = c1.selectbox("Aircraft", sorted({r["aircraft"] for r in rows}), key="ad_ac")
    sub = [r for r in rows if r["aircraft"] == aircraft]
    config = c2.selectbox("Configuration", sorted({r["configuration"] for r in sub}), key="ad_cfg")
    sub = [r for r in sub if r["configuration"] == config]
    version = c3.selectbox("Version", [r["version"] for r in sub], key="ad_ver")
    summary, tables = _database(aircraft, config, int(version))
    st.caption(
        f"status {summary['status']} · runs {', '.join(map(str, summary['runs'])) or '-'}"
        f" · {summary['n_estimates']} estimates · built by {summary['created_by']}"
    )
    for w in summary["warnings"]:
        st.warning(ui.plain(w))
    overview = pd.DataFrame(
        [
            {
                "coefficient": n,
                "predicted": c.prior,
                "prior SE": c.prior_se,
                "table min": float(np.min(c.value)),
                "table max": float(np.max(c.value)),
                "nodes with flight data": int((c.n_points > 0).sum()),
                "flight weight (max)": float(np.max(c.flight_weight)),
            }
            for n, c in tables.coefficients.items()
        ]
    )
    st.subheader("Coefficients")
    st.dataframe(overview, hide_index=True, width="stretch", key="ad_overview")
    names = list(tables.coefficients)
    flown = [n for n in names if (tables.coefficients[n].n_points > 0).any()]
    name = st.selectbox(
        "Coefficient", names, index=names.index(flown[0]) if flown else 0, key="ad_coef"
    )
    c = tables.coefficients[name]
    g = c.grid
    st.subheader(f"{name} table")
    if len(g.axes) == 2:
        rows_l = [
            f"{v * (180 / np.pi):.1f}°" if g.axes[0] == "alpha" else f"{v:g}"
            for v in g.breakpoints[0]
        ]
        grid = pd.DataFrame(
            c.value, index=rows_l, columns=[f"{g.axes[1]} {v:g}" for v in g.breakpoints[1]]
        )
        grid.index.name = g.axes[0]
        st.dataframe(grid, width="stretch", key="ad_grid")
    else:
        st.dataframe(
            pd.DataFrame({g.axes[0]: g.breakpoints[0], name: c.value}),
            hide_index=True,
            key="ad_grid",
        )
    st.plotly_chart(
        aero_plots.carpet(name, g.axes, g.breakpoints, c.value, c.std_error, c.prior),
        width="stretch",
        key="ad_carpet",
    )
    pts = [p for p in tables.points if p["parameter"] == name]
    st.subheader("Flight estimates against the prediction")
    if pts:
        axis = st.selectbox("Against", list(g.axes), key="ad_axis")
        st.plotly_chart(
            aero_plots.flight_vs_predicted(name, axis, pts, c.prior, c.prior_se),
            width="stretch",
            key="ad_fvp",
        )
    else:
        st.info(f"No accepted flight estimate of {name}: the table is the prediction.")
    st.subheader("Proof of match")
    val = summary.get("validation") or {}
    if not val:
        st.info(
            f"Not validated yet: `ftdb aero validate {aircraft} MANEUVER...` "
            f"(-c {config} --version {version})."
        )
        return
    sm = val["summary"]
    up, pr = sm.get("updated_mean"), sm.get("predicted_mean")
    if up is not None and pr is not None:
        st.metric("Mean TIC updated", f"{up:.3f}", delta=f"{up - pr:+.3f} vs predicted",
                  delta_color="inverse")  # fmt: skip
    tic_rows = [
        {
            "maneuver": m["maneuver"],
            "type": m["type"],
            "output": o,
            "TIC updated": m["updated"]["tic"][o],
            "TIC predicted": m["predicted"]["tic"][o],
        }
        for m in val["per_maneuver"]
        for o in m["outputs"]
    ]
    st.dataframe(pd.DataFrame(tic_rows), hide_index=True, width="stretch", key="ad_tic")
    ids = [m["maneuver"] for m in val["per_maneuver"]]
    pick = st.selectbox("Maneuver", ids, key="ad_man")
    entry = next(m for m in val["per_maneuver"] if m["maneuver"] == pick)
    st.plotly_chart(aero_plots.proof_of_match(entry), width="stretch", key="ad_pom")
