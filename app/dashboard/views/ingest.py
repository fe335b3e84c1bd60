"""Ingest: upload small files with a channel profile, run the ingest pipeline
(``ingest.pipeline``) on them, and show the results and the latest records."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import pandas as pd
import streamlit as st

from app.dashboard import data, ui

MAX_MB = 200


def render() -> None:
    ui.run_page("Ingest", _body, caption=f"Small files only (up to {MAX_MB} MB each).")


def _profiles() -> list[str]:
    try:
        from ingest.profiles.loader import builtin_profiles
    except ImportError:
        return []
    return sorted(builtin_profiles())


def _pipeline() -> Any:
    """ingest.pipeline.ingest_paths, or None when the ingest part is not installed."""
    try:
        from ingest.pipeline import ingest_paths
    except ImportError:
        return None
    return ingest_paths


def run_ingest(
    fn: Any,
    paths: list[Path],
    *,
    profile: str | None,
    aircraft: str | None,
    sortie: str | None,
    compat: bool,
) -> list[dict[str, Any]]:
    """Run the pipeline on the files; one result row per file (failures as rows too)."""
    results = fn(
        data.catalog(),
        paths,
        aircraft=aircraft,
        flight=sortie,
        profile=profile,
        config={"compat": "on" if compat else "off"},
    )
    rows = []
    for r in results:
        d = r.as_dict() if hasattr(r, "as_dict") else dict(r)
        rows.append(
            {
                "file": Path(str(d.get("path", ""))).name,
                "status": d.get("status"),
                "record_id": d.get("record_id"),
                "format": d.get("format"),
                "channels": d.get("channels"),
                "duration_s": d.get("duration_s"),
                "verdict": d.get("verdict"),
                "error": d.get("error") or "",
            }
        )
    return rows


def _body() -> None:
    fn = _pipeline()
    if fn is None:
        st.warning(
            "The ingest pipeline (ingest.pipeline) is not available in this installation; "
            "use `ftdb ingest` once it is."
        )
    profiles = _profiles()
    aircraft = data.filter_options()["aircraft"]
    with st.form("ig_form", clear_on_submit=True):
        files = st.file_uploader("Files", accept_multiple_files=True, key="ig_files")
        c1, c2, c3 = st.columns(3)
        profile = c1.selectbox("Channel profile", ["(from sidecar)", *profiles], key="ig_profile")
        ac = c2.selectbox("Aircraft", ["(from sidecar)", *aircraft], key="ig_aircraft")
        sortie = c3.text_input("Sortie (blank: from sidecar)", key="ig_sortie")
        compat = st.checkbox("Run the compatibility check per maneuver", key="ig_compat")
        go = st.form_submit_button("Ingest", disabled=fn is None)
    if go and files and fn is not None:
        with tempfile.TemporaryDirectory() as tmp:
            paths = []
            for f in files:
                if f.size > MAX_MB * 1e6:
                    st.error(f"{ui.plain(f.name)}: larger than {MAX_MB} MB; use `ftdb ingest`.")
                    continue
                p = Path(tmp) / Path(f.name).name
                p.write_bytes(f.getvalue())
                if not p.name.endswith(".flight.json"):  # sidecars are found next to the file
                    paths.append(p)
            with st.spinner("Ingesting..."):
                rows = run_ingest(
                    fn, paths,
                    profile=None if profile == "(from sidecar)" else profile,
                    aircraft=None if ac == "(from sidecar)" else ac,
                    sortie=sortie.strip() or None, compat=compat,
                )  # fmt: skip
        data.forget_version()
        st.session_state["ig_results"] = rows
    if st.session_state.get("ig_results"):
        st.subheader("Results")
        st.dataframe(pd.DataFrame(st.session_state["ig_results"]), hide_index=True, width="stretch")
    st.subheader("Latest records")
    rec = data.recent_records(20)
    if rec.empty:
        ui.empty("records")
    else:
        st.dataframe(rec, hide_index=True, width="stretch")
