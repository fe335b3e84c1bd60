"""End to end in a real browser: `ftdb app` on a populated catalog (`ftdb demo --quick` plus
app.dashboard.sample), driven by Playwright with Debian's headless chromium. Visits every page
by its URL, runs a maneuver query, opens a maneuver plot, accepts an estimate, follows a test
point to its maneuvers, and saves a screenshot of each page under artifacts/screenshots/."""

from __future__ import annotations

import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import func, select

CHROMIUM = Path("/usr/bin/chromium")
REPO = Path(__file__).resolve().parents[1]
SHOTS = REPO / "artifacts" / "screenshots"
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
PAGES = {
    "overview": "Overview",
    "flights": "Flights and records",
    "maneuvers": "Maneuvers",
    "checks": "Data checks",
    "estimates": "Estimates",
    "polars": "Drag polars",
    "aero": "Aero database",
    "design": "Input design",
    "testpoints": "Test points",
    "ingest": "Ingest",
}

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is not installed"),
]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory, demo_catalog) -> Iterator[tuple[str, object]]:
    """`ftdb app` on a sample catalog in a subprocess on a free port; yields (url, catalog)."""
    from app.dashboard import browse, sample
    from ftdb.catalog import Catalog

    root = tmp_path_factory.mktemp("browser")
    # A copy of the session's quick demo (simulated flights through the real ingest pipeline
    # and analysis jobs), then the sample data on top: campaign, more runs, polars, designs.
    for f in demo_catalog.root.glob("catalog.db*"):  # with any WAL file
        shutil.copy2(f, root / f.name)
    shutil.copytree(demo_catalog.data, root / "store")
    url_db = f"sqlite:///{(root / 'catalog.db').as_posix()}"
    cat = Catalog.open(url=url_db, data=(root / "store").as_posix())
    cat.init()
    _model_polar(cat)
    sample.fill(cat, n_flights=2, n_maneuvers=80)
    try:
        with browse.serve(url_db, (root / "store").as_posix(), user="browser-tester",
                          log=root / "server.log", cwd=root) as base:  # fmt: skip
            yield base, cat
    finally:
        cat.close()


def _model_polar(cat) -> None:
    """A model-based polar run (the polar job, method model) on the quick demo's drag
    maneuvers of the first aircraft, beside the demo's direct ones."""
    from analysis.jobs.polar import demo_plan, run_polar

    plan = demo_plan(cat, quick=True)
    run_polar(cat, list(plan[0]["maneuvers"]), method="model")


@pytest.fixture(scope="module")
def browser_page(server):
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.set_default_timeout(60_000)
        yield page
        browser.close()


#: Longest wait for a script run [ms]: a page's first run with cold caches on a loaded machine.
SETTLE_MS = 90_000


def _settle(page) -> None:
    """Wait until Streamlit has finished the script run and the tables have drawn."""
    page.wait_for_timeout(200)
    page.wait_for_function(
        "() => document.querySelector('[data-testid=\"stApp\"]')"
        "?.getAttribute('data-test-script-state') === 'notRunning'",
        timeout=SETTLE_MS,
    )
    page.wait_for_function(
        "() => !document.querySelector('[data-testid=\"stSkeleton\"]')", timeout=SETTLE_MS
    )
    page.wait_for_timeout(300)


def _open(page, base: str, key: str, *, by_url: bool = False) -> None:
    """Go to a page by its URL, or through the sidebar when the app is loaded (no reload)."""
    nav = page.locator('[data-testid="stSidebarNav"]')
    if not by_url and page.url.startswith(base) and nav.count():
        nav.get_by_role("link", name=PAGES[key], exact=True).click()
    else:
        page.goto(f"{base}/{'' if key == 'overview' else key}")
    page.get_by_role("heading", name=PAGES[key], exact=True).first.wait_for()
    _settle(page)


def _no_errors(page) -> None:
    assert page.locator('[data-testid="stException"]').count() == 0
    errors = page.locator('[data-testid="stAlertContentError"]')
    assert errors.count() == 0, errors.all_inner_texts()


def _shot(page, key: str) -> None:
    """Screenshot of the whole page: the viewport is grown to the height of the content (the
    app scrolls inside its own container, so a full-page screenshot would cut it)."""
    SHOTS.mkdir(parents=True, exist_ok=True)
    height = page.evaluate(
        "() => Math.max(...[...document.querySelectorAll("
        '\'[data-testid="stMain"], [data-testid="stMainBlockContainer"]\')]'
        ".map(e => e.scrollHeight), 1000)"
    )
    page.set_viewport_size({"width": 1400, "height": min(int(height) + 40, 6000)})
    page.wait_for_timeout(400)
    page.screenshot(path=str(SHOTS / f"{key}.png"))
    page.set_viewport_size({"width": 1400, "height": 1000})


def _pick(page, label: str, option: str) -> None:
    """Choose ``option`` in the multiselect or selectbox labelled ``label``."""
    box = page.locator('[data-testid="stMultiSelect"], [data-testid="stSelectbox"]').filter(
        has=page.get_by_text(label, exact=True)
    )
    box.first.locator("input").first.click()
    page.get_by_role("option", name=option, exact=True).first.click()
    page.keyboard.press("Escape")
    _settle(page)


def test_every_page_in_a_real_browser(server, browser_page) -> None:
    base, _ = server
    outside: list[str] = []  # requests to any other host (fonts, icons, trackers)

    def _note(request) -> None:
        if not request.url.startswith((base, "data:", "blob:", "about:")):
            outside.append(request.url)

    browser_page.on("request", _note)
    for key in PAGES:
        # By URL for the first pages (a direct link must work: a folder named pages/ once
        # made them blank), through the sidebar for the others (no full reload: faster).
        _open(browser_page, base, key, by_url=key in ("overview", "flights", "maneuvers"))
        _no_errors(browser_page)
        if key in ("flights", "polars", "testpoints"):
            browser_page.locator(".js-plotly-plot >> visible=true").first.wait_for()
        _shot(browser_page, key)
        if key == "checks":
            browser_page.get_by_role("tab", name="Compatibility").click()
            browser_page.locator(".js-plotly-plot >> visible=true").first.wait_for()
            _shot(browser_page, "checks-compatibility")
    browser_page.remove_listener("request", _note)
    assert outside == [], outside


def test_query_and_maneuver_plot(server, browser_page) -> None:
    base, _ = server
    page = browser_page
    _open(page, base, "maneuvers")
    caption = page.get_by_text("maneuver(s) match").first.inner_text()
    _pick(page, "Maneuver type", "short_period")
    after = page.get_by_text("maneuver(s) match").first.inner_text()
    assert int(after.split()[0]) < int(caption.split()[0])
    assert page.locator(".js-plotly-plot").count() == 0
    label = "Maneuvers to overlay (select rows in the table, or pick here)"
    box = page.locator('[data-testid="stMultiSelect"]').filter(has=page.get_by_text(label))
    box.locator("input").first.click()
    page.get_by_role("option", name=re.compile(r"^\d+$")).first.click()
    page.keyboard.press("Escape")
    _settle(page)
    page.locator(".js-plotly-plot").first.wait_for()
    _no_errors(page)
    _shot(page, "maneuvers-query-plot")


def test_accept_an_estimate(server, browser_page) -> None:
    from ftdb.models import AnalysisRun, AuditEntry, Estimate, Review

    base, cat = server
    page = browser_page
    _open(page, base, "estimates")
    page.locator('[data-testid="stRadio"]').get_by_text("accepted", exact=True).click()
    page.get_by_label("Comment").fill("fits well, bounds tight")
    page.get_by_role("button", name="Submit review").click()
    page.get_by_text("saved: accepted, the whole run").first.wait_for()
    _no_errors(page)
    _shot(page, "estimates-accepted")
    with cat.session() as s:
        rev = s.scalars(select(Review).order_by(Review.id.desc())).first()
        audit = s.scalars(
            select(AuditEntry).where(AuditEntry.entity == "review", AuditEntry.entity_id == rev.id)
        ).one()
    assert rev.verdict == "accepted" and rev.comment == "fits well, bounds tight"
    assert audit.user_name == "browser-tester"
    # Two more reviews in the same session, on older runs: each lands where it is meant to.
    with cat.session() as s:
        older = s.execute(
            select(Estimate.run_id, func.min(Estimate.id))
            .join(AnalysisRun, AnalysisRun.id == Estimate.run_id)
            .where(Estimate.parameter == "Cma", AnalysisRun.kind == "derivatives",
                   AnalysisRun.status.in_(("done", "warn")), AnalysisRun.id < rev.run_id)
            .group_by(Estimate.run_id)
            .order_by(Estimate.run_id.desc())
            .limit(2)
        ).all()  # fmt: skip
    for (run_id, cma_id), (verdict, target, comment) in zip(
        older,
        [("rejected", "estimate Cma of run {} (", "Cma bound too wide"),
         ("repeat", "the whole run {} (", "turbulence")],
        strict=True,
    ):  # fmt: skip
        box = page.locator('[data-testid="stSelectbox"]').filter(
            has=page.get_by_text("Run", exact=True)
        )
        box.first.locator("input").first.click()
        page.keyboard.type(f"{run_id}: ")  # the list is long and drawn lazily: filter it
        page.get_by_role("option", name=re.compile(rf"^{run_id}: ")).first.click()
        _settle(page)
        page.locator('[data-testid="stRadio"]').get_by_text(verdict, exact=True).click()
        if target.startswith("estimate"):
            _pick(page, "Applies to", _option(page, "Applies to", target.format(run_id)))
        page.get_by_label("Comment").fill(comment)
        page.get_by_role("button", name="Submit review").click()
        page.get_by_text(f"saved: {verdict}, {target.format(run_id)}").first.wait_for()
        _settle(page)
        _no_errors(page)
        # still on the run just reviewed: its header and the new form name it
        assert page.get_by_text(re.compile(rf"^Reviewing run {run_id} \(")).count() == 1
        assert page.get_by_label("Comment").input_value() == ""  # the next form is empty
        with cat.session() as s:
            last = s.scalars(select(Review).order_by(Review.id.desc())).first()
        assert (last.run_id, last.verdict, last.comment) == (run_id, verdict, comment)
        assert last.estimate_id == (cma_id if target.startswith("estimate") else None)
    _shot(page, "estimates-three-reviews")


def _option(page, label: str, prefix: str) -> str:
    """The full text of the first option of the selectbox ``label`` that starts with prefix."""
    box = page.locator('[data-testid="stSelectbox"]').filter(
        has=page.get_by_text(label, exact=True)
    )
    box.first.locator("input").first.click()
    name = page.get_by_role("option", name=re.compile("^" + re.escape(prefix))).first.inner_text()
    page.keyboard.press("Escape")
    return name.strip()


def test_polars_open_for_every_aircraft_and_run(server, browser_page) -> None:
    from ftdb.models import Aircraft, AnalysisRun, DragPolar

    base, cat = server
    page = browser_page
    with cat.session() as s:
        runs = s.execute(
            select(Aircraft.name, AnalysisRun.id, AnalysisRun.method)
            .join(AnalysisRun, AnalysisRun.aircraft_id == Aircraft.id)
            .where(AnalysisRun.id.in_(select(DragPolar.run_id)))
            .order_by(Aircraft.name, AnalysisRun.id)
        ).all()
    # direct polars of both aircraft (the quick demo), a model-based one (the fixture)
    assert len({n for n, _, _ in runs}) == 2 and {m for _, _, m in runs} == {"direct", "model"}
    _open(page, base, "polars")
    for name, run_id, method in runs:
        _pick(page, "Aircraft", name)
        _pick(page, "Polar run", f"{run_id}: {method}")
        _no_errors(page)
        plot = page.locator(".js-plotly-plot >> visible=true").first
        plot.wait_for()
        names = plot.evaluate("e => e.data.map(t => t.name)")
        assert any(n.endswith(" fit") for n in names), names  # a fitted polar per band
        assert any(n.endswith(" points") for n in names), names  # and its CL-CD points
        assert f"run={run_id}" in page.url  # the permalink of the run in view


def test_test_point_click_through_to_maneuvers(server, browser_page) -> None:
    base, _ = server
    page = browser_page
    _open(page, base, "testpoints")
    page.get_by_role("button", name="Show its maneuvers").click()
    page.get_by_role("heading", name="Maneuvers", exact=True).first.wait_for()
    _settle(page)
    page.get_by_text("Showing maneuvers matched to test point").first.wait_for()
    assert "/maneuvers" in page.url
    _no_errors(page)
    _shot(page, "testpoint-maneuvers")


def test_estimate_trend_across_runs(server, browser_page) -> None:
    base, _ = server
    page = browser_page
    _open(page, base, "estimates")
    page.locator('[data-testid="stButtonGroup"]').get_by_text("Across runs", exact=True).click()
    _settle(page)
    plot = page.locator(".js-plotly-plot >> visible=true").first
    plot.wait_for()
    assert "Mach number [-]" in plot.inner_text() and "±2σ" in plot.inner_text()
    _no_errors(page)
    _shot(page, "estimates-across-runs")


def test_a_filter_error_check_with_its_wind(server, browser_page) -> None:
    """The compatibility tab on the demo's filter-error check (a turbulent maneuver under the
    default method auto): record summary with the method column, the turbulence estimates and
    the reconstructed wind plot, no Streamlit exception."""
    from ftdb.models import CheckResult, Record

    base, cat = server
    page = browser_page
    with cat.session() as s:
        rows = s.scalars(select(CheckResult).where(CheckResult.name == "compatibility")).all()
        check = next(r for r in rows if (r.figures or {}).get("method") == "filter_error")
        cid, rid = check.id, check.record_id
        source = s.get(Record, rid).source_name
    _open(page, base, "checks")
    page.get_by_role("tab", name="Compatibility").click()
    _settle(page)
    _pick(page, "Record", f"{rid}: {source}")
    box = page.locator('[data-testid="stSelectbox"]').filter(
        has=page.get_by_text("Compatibility result", exact=True)
    )
    box.first.locator("input").first.click()
    page.get_by_role("option", name=re.compile(rf"^{cid}: ")).first.click()
    page.keyboard.press("Escape")
    _settle(page)
    _no_errors(page)
    page.get_by_text("Method: filter error", exact=True).first.wait_for()
    page.get_by_text("Turbulence intensity σ", exact=True).first.wait_for()
    wind = page.locator(".js-plotly-plot").filter(has_text="wind_n [m/s]").first
    wind.scroll_into_view_if_needed()
    wind.wait_for()
    assert {"wind_e [m/s]", "wind_d [m/s]", "time [s]"} <= set(
        re.findall(r"wind_[ned] \[m/s\]|time \[s\]", wind.inner_text())
    )
    _no_errors(page)
    _shot(page, "checks-filter-error")


def _layout_titles(page) -> list[str]:
    """Axis titles of every plotly figure on the page, read from the figures' layout JSON."""
    return page.evaluate(
        "() => [...document.querySelectorAll('.js-plotly-plot')].flatMap(e =>"
        " Object.entries(e.layout || {}).filter(([k]) => /^[xy]axis\\d*$/.test(k))"
        " .map(([, a]) => (a.title && a.title.text) || ''))"
    )


def test_permalinks_open_without_an_exception(server, browser_page) -> None:
    """Every permalink opens on what it names (fresh load of the URL), with units in every axis
    title of the figure JSON; unknown pages and ids say so."""
    from ftdb.models import AnalysisRun, DragPolar, Maneuver, RunInput, TestPoint

    base, cat = server
    page = browser_page
    with cat.session() as s:
        mid, run_id = s.execute(select(RunInput.maneuver_id, RunInput.run_id).limit(1)).one()
        record = s.get(Maneuver, mid).record_id
        polar_run = s.scalar(
            select(AnalysisRun.id).where(AnalysisRun.method == "model", AnalysisRun.kind == "polar")
        )
        tp = s.scalar(select(TestPoint.id).order_by(TestPoint.id.desc()))
        assert s.scalar(select(func.count()).where(DragPolar.run_id == polar_run))
    # (link, page heading, picker or text, what it shows); the other links: test_dashboard_links
    links = [
        (f"flights?record={record}&t0=30&t1=90", "Flights and records", "Record", f"{record}: "),
        (f"maneuvers?maneuver={mid}", "Maneuvers", None, f"Maneuver {mid}:"),
        (f"estimates?run={run_id}", "Estimates", "Run", f"{run_id}: "),
        (f"polars?run={polar_run}", "Drag polars", "Polar run", f"{polar_run}: model"),
        (f"testpoints?test_point={tp}", "Test points", "Test point", f"{tp}: "),
    ]
    for path, heading, picker, text in links:
        page.goto(f"{base}/{path}")
        page.get_by_role("heading", name=heading, exact=True).first.wait_for()
        _settle(page)
        _no_errors(page)
        if picker:
            box = page.locator('[data-testid="stSelectbox"]').filter(
                has=page.get_by_text(picker, exact=True)
            )
            shown = box.first.locator("input").first.input_value()  # the picked option
            assert shown.startswith(text), (path, text, shown)
        else:
            assert page.get_by_text(text).count() >= 1, (path, text)
        key = path.split("?")[1].split("&")[0]
        assert key in page.url, (path, page.url)  # the link stays the page's URL
        titles = [t for t in _layout_titles(page) if t]
        bad = [t for t in titles if not re.search(r"\[[^\]]+\]", t) and t not in
               ("maneuvers", "parameter")]  # fmt: skip
        assert not bad, (path, bad)
    page.goto(f"{base}/estimates?run=99999")
    page.get_by_text("Run 99999 (from the link) is not in the catalog").first.wait_for()
    page.goto(f"{base}/nonexistent")
    page.get_by_text("Page not found").first.wait_for()  # Streamlit's dialog; Overview below
    page.get_by_role("heading", name="Overview", exact=True).first.wait_for()
    page.keyboard.press("Escape")


#: Pixel position, in the figure, of the marker of maneuver ``mid`` in the maneuver lane.
MARKER_XY = """(e, mid) => {
  const d = e.data.find(t => t.name.startsWith('maneuver (click'));
  const i = d.customdata.indexOf(mid);
  const xa = e._fullLayout.xaxis, ya = e._fullLayout.yaxis;
  return [xa._offset + xa.l2p(d.x[i]), ya._offset + ya.l2p(d.y[i])];
}"""


def test_linked_plot_hover_and_a_maneuver_band_click(server, browser_page) -> None:
    """The record plot: one hover box lists every channel at the cursor (shared hover line
    across the subplots); a click on a maneuver marker opens that maneuver's page."""
    from ftdb.models import Maneuver

    base, cat = server
    page = browser_page
    with cat.session() as s:
        m = s.scalars(select(Maneuver).order_by(Maneuver.id).limit(1)).one()
        record, t0, t1, mid = m.record_id, m.t_start, m.t_end, m.id
    page.goto(f"{base}/flights?record={record}&t0={max(t0 - 20, 0):.1f}&t1={t1 + 20:.1f}")
    _settle(page)
    plot = page.locator(".js-plotly-plot >> visible=true").first
    plot.scroll_into_view_if_needed()
    channels = plot.evaluate("e => e.data.map(t => t.name).filter(n => !n.startsWith('man'))")
    box = plot.locator(".nsewdrag").nth(1).bounding_box()  # the first channel's subplot
    page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5)
    hover = plot.locator(".hoverlayer .legend")
    hover.wait_for()
    assert all(c in hover.text_content() for c in channels), (channels, hover.text_content())
    x, y = plot.evaluate(MARKER_XY, mid)
    origin = plot.bounding_box()
    page.mouse.click(origin["x"] + x, origin["y"] + y)
    page.get_by_role("heading", name="Maneuvers", exact=True).first.wait_for()
    _settle(page)
    assert page.get_by_text(f"Maneuver {mid}:").count() == 1 and f"maneuver={mid}" in page.url
    _no_errors(page)
