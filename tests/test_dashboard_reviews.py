"""Reviews in the dashboard land where they are meant to: several reviews in one session each
go to the run and estimate in view, the form starts empty every time, refused reviews say why
and store nothing; the drag-polar page opens on model-based runs; user text shows literally."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest
from sqlalchemy import select

pytest.importorskip("streamlit")

from app.dashboard import sample  # noqa: E402
from ftdb.catalog import Catalog  # noqa: E402
from ftdb.models import Estimate, Review  # noqa: E402
from tests.test_dashboard_pages import page, problems  # noqa: E402


def _submit(at, run_id: int, verdict: str | None, comment: str = "", estimate: int = 0) -> None:
    """Pick the run, fill the (fresh) review form and submit it."""
    if at.selectbox(key="es_run").value != run_id:
        at.selectbox(key="es_run").set_value(run_id).run()
    key = f"es_review_n_{run_id}"
    n = at.session_state[key] if key in at.session_state else 0  # noqa: SIM401 - no .get
    if verdict is not None:
        at.radio(key=f"es_verdict_{run_id}_{n}").set_value(verdict)
    at.selectbox(key=f"es_target_{run_id}_{n}").set_value(estimate)
    at.text_area(key=f"es_comment_{run_id}_{n}").set_value(comment)
    [b for b in at.button if b.label == "Submit review"][0].click().run()


def _reviews(catalog: Catalog) -> list[tuple]:
    with catalog.session() as s:
        rows = s.scalars(select(Review).order_by(Review.id)).all()
        return [(r.run_id, r.estimate_id, r.verdict, r.comment) for r in rows]


def test_three_reviews_in_one_session_land_on_their_run_and_estimate(catalog: Catalog) -> None:
    ids = sample.fill(catalog, n_flights=1, n_maneuvers=20, n_runs=5)
    before = _reviews(catalog)
    first, second, third = ids.run_ids[3], ids.run_ids[2], ids.run_ids[0]
    with catalog.session() as s:
        cma = s.scalar(
            select(Estimate.id).where(Estimate.run_id == second, Estimate.parameter == "Cma")
        )
    at = page("estimates").run()
    assert at.selectbox(key="es_run").value == ids.run_ids[-1]  # the newest run opens first
    _submit(at, first, "accepted", "good fit")
    _submit(at, second, "rejected", "Cma bound too wide", estimate=cma)
    _submit(at, third, "repeat", "turbulence at the start")
    assert not problems(at), problems(at)
    assert _reviews(catalog)[len(before) :] == [
        (first, None, "accepted", "good fit"),
        (second, cma, "rejected", "Cma bound too wide"),
        (third, None, "repeat", "turbulence at the start"),
    ]
    # The page stays on the run just reviewed; its next form is empty (no verdict, no text).
    assert at.selectbox(key="es_run").value == third
    assert at.radio(key=f"es_verdict_{third}_1").value is None
    assert at.text_area(key=f"es_comment_{third}_1").value == ""
    saved = [m.value for m in at.success]
    assert len(saved) == 1 and f"repeat, the whole run {third} (derivatives" in saved[0]
    # The run picker and the header show the rolled-up status of the estimate verdict.
    at.selectbox(key="es_run").set_value(second).run()
    assert any("review **accepted, 1 estimate rejected**" in m.value for m in at.markdown)
    labels = at.selectbox(key="es_run").options
    assert any(o.endswith("— accepted, 1 estimate rejected") for o in labels), labels
    table = next(d.value for d in at.dataframe if "applies_to" in d.value.columns)
    assert list(table["applies_to"]) == ["estimate Cma", "run"]  # newest first
    assert list(table["reviewer"]) == [catalog.user, "sample-reviewer"]  # tester (SQLite)
    assert "reviewer_id" not in table.columns and "estimate_id" not in table.columns


@pytest.mark.parametrize(
    ("verdict", "comment", "message"),
    [
        (None, "", "Pick a verdict"),
        ("rejected", "", "needs a comment"),
        ("accepted", "x" * 50_000, "50,000 characters"),
    ],
)
def test_refused_reviews_say_why_and_store_nothing(
    catalog: Catalog, verdict: str | None, comment: str, message: str
) -> None:
    ids = sample.fill(catalog, n_flights=1, n_maneuvers=10, n_runs=2)
    before = _reviews(catalog)
    at = page("estimates").run()
    _submit(at, ids.run_ids[0], verdict, comment)
    assert not at.exception
    assert [e.value for e in at.error if message in e.value], [e.value for e in at.error]
    assert _reviews(catalog) == before


def _polar_run(catalog: Catalog, aircraft_id: int, *, with_points: bool) -> int:
    """A model-based polar run of two bands; its points (if stored) carry no band (-1)."""
    from ftdb.models import AnalysisRun, DragPolar
    from ftdb.store import make_table, seconds_to_ns

    rng = np.random.default_rng(3)
    path = None
    if with_points:
        mach = np.concatenate([np.full(50, 0.35), np.full(50, 0.55)])
        cl = rng.uniform(0.1, 0.9, mach.size)
        cols = {"mach": mach, "cl": cl, "cd": 0.02 + 0.06 * cl**2, "flags": np.zeros(mach.size),
                "band": np.full(mach.size, -1.0)}  # fmt: skip
        path = catalog.store.write(make_table(seconds_to_ns(np.arange(mach.size) * 0.1), cols)).path
    with catalog.session() as s:
        run = AnalysisRun(kind="polar", method="model", model="CD = CD0 + k CL^2",
                          aircraft_id=aircraft_id, status="done", store_path=path)  # fmt: skip
        s.add(run)
        s.flush()
        for lo, hi in ((0.3, 0.4), (0.5, 0.6)):
            s.add(DragPolar(run_id=run.id, mach_low=lo, mach_high=hi, mach_mean=(lo + hi) / 2,
                            cd0=0.02, cd0_se=0.001, k=0.06, k_se=0.002, oswald_e=0.8,
                            ld_max=14.4, cl_ld_max=0.58, n_points=0, points_path=path,
                            details={}))  # fmt: skip
        return run.id


def _n(values: list | dict) -> int:
    """Length of a plotly array (a list, or a typed array {"dtype", "bdata"})."""
    if isinstance(values, dict):
        return len(base64.b64decode(values["bdata"])) // np.dtype(values["dtype"]).itemsize
    return len(values)


def test_polar_page_opens_on_model_based_runs(catalog: Catalog) -> None:
    ids = sample.fill(catalog, n_flights=1, n_maneuvers=5, n_runs=1)
    bare = _polar_run(catalog, ids.aircraft_id, with_points=False)
    newest = _polar_run(catalog, ids.aircraft_id, with_points=True)
    at = page("polars").run()
    assert not problems(at), problems(at)
    assert at.selectbox(key="dp_run").value == newest
    traces = json.loads(at.get("plotly_chart")[0].proto.spec)["data"]
    points = [t for t in traces if t["name"].endswith("points")]
    assert len(points) == 2 and all(_n(t["x"]) == 50 for t in points)  # 50 per Mach band
    at.selectbox(key="dp_run").set_value(bare).run()
    assert not problems(at), problems(at)
    traces = json.loads(at.get("plotly_chart")[0].proto.spec)["data"]
    assert not [t for t in traces if t["name"].endswith("points")]


def test_markdown_in_notes_is_shown_literally(catalog: Catalog) -> None:
    sample.fill(catalog, n_flights=1, n_maneuvers=5, n_runs=1)
    link = "[click here](https://example.invalid/x) <b>bold</b>"
    at = page("maneuvers").run()
    mid = at.selectbox(key="mn_edit_id").value
    at.text_input(key=f"mn_edit_notes_{mid}").set_value(link)
    [b for b in at.button if b.label == "Save labels"][0].click().run()
    assert not problems(at), problems(at)
    msg = [m.value for m in at.success if "relabelled" in m.value]
    assert len(msg) == 1
    # brackets, the URL scheme and the tag are escaped: no link, no tag is rendered
    assert not re.search(r"(?<!\\)[\[\]<>]|https://", msg[0]), msg[0]
    assert "\\[click here\\](https\\://example.invalid/x) \\<b\\>bold\\</b\\>" in msg[0]


def test_predicted_speed_is_drawn_in_m_s_and_angles_in_deg() -> None:
    from app.dashboard import plots

    t = np.linspace(0.0, 1.0, 11)
    fig = plots.response(t, {"vtas": 2.0 * t, "q": 0.1 * t, "nz": 0.5 * t})
    titles = [fig.layout[f"yaxis{i or ''}"].title.text for i in ("", 2, 3)]
    assert titles == ["Δvtas [m/s]", "Δq [deg/s]", "Δnz [-]"]
    ys = [np.asarray(d.y, dtype=float) for d in fig.data]
    np.testing.assert_allclose(ys[0], 2.0 * t, rtol=1e-12)  # m/s as computed, no 57.3
    np.testing.assert_allclose(ys[1], np.degrees(0.1 * t), rtol=1e-12)
    np.testing.assert_allclose(ys[2], 0.5 * t, rtol=1e-12)


def test_design_limit_warnings_are_in_the_page_units(catalog: Catalog) -> None:
    sample.fill(catalog, n_flights=1, n_maneuvers=5, n_runs=1)
    at = page("design").run()
    at.selectbox(key="ds_kind").set_value("doublet")
    at.number_input(key="ds_amp").set_value(15.0)  # large enough to pass the 5 deg alpha limit
    [b for b in at.button if b.label == "Design"][0].click().run()
    assert not problems(at), problems(at)
    peaks = next(c.value for c in at.caption if c.value.startswith("Peak"))
    alpha_peak = float(peaks.split("alpha ")[1].split(" deg")[0])
    limit = [w.value for w in at.warning if w.value.startswith("predicted |alpha|")]
    assert limit == [f"predicted |alpha| {alpha_peak:.3g} deg exceeds the limit 5 deg"]
    assert 5.0 < alpha_peak < 90.0  # in deg: the rad figure would be below 1.6
