"""Entry script of the review dashboard (``ftdb app`` runs ``streamlit run`` on this file).

Builds the multipage app with st.navigation; each page is the ``render`` function of a module in
``app/dashboard/views``. The catalog comes from the settings (FTDB_URL, FTDB_DATA, ftdb.toml).
"""

from __future__ import annotations

import streamlit as st

from app.dashboard import login, ui
from app.dashboard.views import (
    aero,
    checks,
    design,
    estimates,
    flights,
    ingest,
    maneuvers,
    overview,
    polars,
    testpoints,
)

# (key, module, title, icon) in menu order; the key is also the page's URL path.
PAGE_LIST = (
    ("overview", overview, "Overview", ":material/dashboard:"),
    ("flights", flights, "Flights and records", ":material/flight:"),
    ("maneuvers", maneuvers, "Maneuvers", ":material/timeline:"),
    ("checks", checks, "Data checks", ":material/rule:"),
    ("estimates", estimates, "Estimates", ":material/functions:"),
    ("polars", polars, "Drag polars", ":material/show_chart:"),
    ("aero", aero, "Aero database", ":material/table_chart:"),
    ("design", design, "Input design", ":material/graphic_eq:"),
    ("testpoints", testpoints, "Test points", ":material/grid_on:"),
    ("ingest", ingest, "Ingest", ":material/upload_file:"),
)


def main() -> None:
    st.set_page_config(page_title="ftdb review", page_icon="✈️", layout="wide")
    pages = []
    for key, module, title, icon in PAGE_LIST:
        page = st.Page(
            module.render, title=title, icon=icon, url_path=key, default=key == "overview"
        )
        ui.PAGES[key] = page
        pages.append(page)
    nav = st.navigation(pages)
    login.guard(nav.run)  # the signed-in user is who writes (app/dashboard/login.py)


main()
