"""Dashboard pages under streamlit.testing AppTest: every page on an empty and on a populated
catalog, filters that change results, reviews and label edits that write audited rows, cache
invalidation when the catalog changes, and errors shown as messages instead of tracebacks."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import func, select, update

pytest.importorskip("streamlit")
from streamlit.testing.v1 import AppTest  # noqa: E402

from app.dashboard import sample  # noqa: E402
from ftdb.catalog import Catalog  # noqa: E402
from ftdb.models import AuditEntry, Flight, InputDesign, Maneuver, Review, TestPoint  # noqa: E402

PAGES = (
    "overview",
    "flights",
    "maneuvers",
    "checks",
    "estimates",
    "polars",
    "design",
    "testpoints",
    "ingest",
)
TIMEOUT = 60


def page(name: str) -> AppTest:
    """An AppTest running one page module's render() on its own."""
    return AppTest.from_string(
        f"from app.dashboard.views.{name} import render\nrender()", default_timeout=TIMEOUT
    )


def problems(at: AppTest) -> list[str]:
    """Exceptions and error messages on the page."""
    return [str(e.value) for e in at.exception] + [str(e.value) for e in at.error]


def _make_catalog(root: Path, fill: bool) -> tuple[Catalog, object, dict[str, str]]:
    env = {
        "FTDB_URL": f"sqlite:///{(root / 'catalog.db').as_posix()}",
        "FTDB_DATA": (root / "store").as_posix(),
        "FTDB_USER": "tester",
    }
    cat = Catalog.open(url=env["FTDB_URL"], data=env["FTDB_DATA"])
    cat.init()
    ids = sample.fill(cat, n_maneuvers=80, seed=1) if fill else None
    return cat, ids, env


@pytest.fixture(scope="module")
def _populated_db(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple]:
    cat, ids, env = _make_catalog(tmp_path_factory.mktemp("dash-full"), True)
    yield cat, ids, env
    cat.close()


@pytest.fixture(scope="module")
def _empty_db(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple]:
    cat, ids, env = _make_catalog(tmp_path_factory.mktemp("dash-empty"), False)
    yield cat, ids, env
    cat.close()


def _use(db: tuple, monkeypatch: pytest.MonkeyPatch) -> tuple[Catalog, object]:
    cat, ids, env = db
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    monkeypatch.delenv("FTDB_CONFIG", raising=False)
    return cat, ids


@pytest.fixture
def populated(_populated_db: tuple, monkeypatch: pytest.MonkeyPatch) -> tuple[Catalog, object]:
    """The shared SQLite catalog filled by app.dashboard.sample (for read-only tests)."""
    return _use(_populated_db, monkeypatch)


@pytest.fixture
def empty(_empty_db: tuple, monkeypatch: pytest.MonkeyPatch) -> tuple[Catalog, object]:
    """A shared, initialised, empty SQLite catalog (for read-only tests)."""
    return _use(_empty_db, monkeypatch)


@pytest.mark.parametrize("name", PAGES)
def test_page_renders_on_empty_catalog(empty, name: str) -> None:
    at = page(name).run()
    assert not problems(at), problems(at)
    assert at.title and at.title[0].value


@pytest.mark.parametrize("name", PAGES)
def test_page_renders_on_populated_catalog(populated, name: str) -> None:
    at = page(name).run()
    assert not problems(at), problems(at)
    assert not at.warning or name == "ingest", [w.value for w in at.warning]


def test_overview_counts_match_catalog(populated) -> None:
    cat, _ = populated
    at = page("overview").run()
    metrics = {m.label: m.value for m in at.metric}
    with cat.session() as s:
        n_man = s.scalar(select(func.count()).select_from(Maneuver))
    assert metrics["maneuvers"] == f"{n_man:,}"
    assert metrics["analysis runs"] == "13"


def test_maneuver_filters_change_results(populated) -> None:
    cat, _ = populated
    at = page("maneuvers").run()
    with cat.session() as s:
        total = s.scalar(select(func.count()).select_from(Maneuver))
        n_dr = s.scalar(select(func.count()).where(Maneuver.type == "dutch_roll"))
        n_fast = s.scalar(
            select(func.count()).where(Maneuver.type == "dutch_roll", Maneuver.mach >= 0.5)
        )
    assert len(at.dataframe[0].value) == total
    at.multiselect(key="mn_types").set_value(["dutch_roll"]).run()
    assert not problems(at)
    df = at.dataframe[0].value
    assert len(df) == n_dr and set(df["type"]) == {"dutch_roll"}
    at.slider(key="mn_mach").set_value((0.5, 2.0)).run()
    df = at.dataframe[0].value
    assert len(df) == n_fast and (df["mach"] >= 0.5).all()
    assert 0 < n_fast < n_dr < total


def test_maneuver_overlay_and_relabel_is_audited(catalog: Catalog) -> None:
    sample.fill(catalog, n_flights=1, n_maneuvers=10, n_runs=2)
    at = page("maneuvers").run()
    first = int(at.dataframe[0].value["id"].iloc[0])
    at.multiselect(key="mn_plot_ids").set_value([first]).run()
    assert not problems(at)
    charts = at.get("plotly_chart")
    assert charts, "no overlay plot"
    assert at.selectbox(key="mn_edit_id").value == first
    at.selectbox(key=f"mn_edit_type_{first}").set_value("other")  # inside the form: no run yet
    [b for b in at.button if b.label == "Save labels"][0].click().run()
    assert not problems(at)
    with catalog.session() as s:
        m = s.get(Maneuver, first)
        entry = s.scalars(
            select(AuditEntry).where(AuditEntry.entity == "maneuver", AuditEntry.entity_id == first)
        ).one()
    assert m.type == "other" and m.source == "manual"
    assert entry.changes["type"][1] == "other" and entry.user_name == catalog.user


def test_review_writes_a_review_row_and_audit_entry(catalog: Catalog) -> None:
    ids = sample.fill(catalog, n_flights=1, n_maneuvers=20, n_runs=5)
    run_id = ids.run_ids[-1]
    at = page("estimates").run()
    at.selectbox(key="es_run").set_value(run_id).run()
    assert not problems(at)
    at.radio(key=f"es_verdict_{run_id}_0").set_value("rejected")
    at.text_area(key=f"es_comment_{run_id}_0").set_value("Cma bound too wide")
    submit = [b for b in at.button if b.label == "Submit review"][0]
    submit.click().run()
    assert not problems(at), problems(at)
    with catalog.session() as s:
        rev = s.scalars(select(Review).where(Review.run_id == run_id)).all()
        audit = s.scalars(select(AuditEntry).where(AuditEntry.entity == "review")).all()
    assert [(r.verdict, r.comment) for r in rev] == [("rejected", "Cma bound too wide")]
    assert audit[-1].entity_id == rev[0].id and audit[-1].changes["verdict"] == "rejected"
    assert any("saved" in str(s.value) for s in at.success)


def test_estimates_across_runs_plot(populated) -> None:
    at = page("estimates").run()
    at.segmented_control(key="es_view").set_value("Across runs").run()
    assert not problems(at)
    at.selectbox(key="es_param").set_value("Cmq").run()
    at.selectbox(key="es_x").set_value("altitude").run()
    assert not problems(at)
    layout = json.loads(at.get("plotly_chart")[0].proto.spec)["layout"]
    assert layout["xaxis"]["title"]["text"] == "pressure altitude [m]"
    assert layout["yaxis"]["title"]["text"].startswith("Cmq [1/rad]")


def test_flights_time_window_reloads_detail(populated) -> None:
    at = page("flights").run()
    assert not problems(at)
    full = [c.value for c in at.caption if "samples drawn" in c.value][0]
    at.slider(key="fl_window_1").set_value((10.0, 20.0)).run()
    assert not problems(at)
    part = [c.value for c in at.caption if "samples drawn" in c.value][0]
    n_full = int(full.split(" of ")[1].split()[0].replace(",", ""))
    n_part = int(part.split(" of ")[1].split()[0].replace(",", ""))
    shown_full = int(full.split(" of ")[0].replace(",", ""))
    # 4 channels x 300 s x 50 Hz are downsampled; the 10 s window is drawn in full detail.
    assert shown_full < n_full and shown_full <= 4 * 4000
    assert n_part == 4 * (10 * 50 + 1)  # [10, 20] s inclusive at 50 Hz, 4 channels
    assert part.split(" of ")[0].replace(",", "") == str(n_part)


def test_cache_follows_catalog_changes(catalog: Catalog, monkeypatch) -> None:
    from app.dashboard import data

    monkeypatch.setattr(data, "VERSION_TTL_S", 0.0)  # as if each run came a second later
    at = page("overview").run()
    assert {m.label: m.value for m in at.metric}["flights"] == "0"
    sample.fill(catalog, n_flights=2, n_maneuvers=5, n_runs=1)
    at.run()
    assert {m.label: m.value for m in at.metric}["flights"] == "2"
    with catalog.session() as s:  # a delete leaves max(id) alone; the row count changes
        s.delete(s.scalars(select(InputDesign)).one())
    at.run()
    assert {m.label: m.value for m in at.metric}["input designs"] == "0"
    from ftdb.testpoints import match

    with catalog.session() as s:  # an unaudited update: test-point matching
        s.execute(update(Maneuver).values(test_point_id=None))
    at = page("testpoints").run()
    before = {m.label: m.value for m in at.metric}
    match(catalog, 1)
    at.run()
    after = {m.label: m.value for m in at.metric}
    assert int(before["planned"]) == 10 and int(after["planned"]) < 10


def test_design_form_saves_design_linked_to_test_point(catalog: Catalog) -> None:
    ids = sample.fill(catalog, n_flights=1, n_maneuvers=5, n_runs=1)
    at = page("design").run()
    at.selectbox(key="ds_kind").set_value("doublet")
    at.number_input(key="ds_omega").set_value(4.0)
    [b for b in at.button if b.label == "Design"][0].click().run()
    assert not problems(at), problems(at)
    band = {m.label: m.value for m in at.metric}["half-power band [rad/s]"]
    lo, hi = (float(x) for x in band.split("–"))
    assert lo < 4.0 < hi  # a doublet designed for omega_n covers it (Klein & Morelli ch. 9)
    assert len(at.get("plotly_chart")) == 3  # signal, spectrum, predicted response
    tp = ids.test_point_ids[0]
    at.selectbox(key="ds_tp").set_value(tp)
    [b for b in at.button if b.label == "Save design"][0].click().run()
    assert not problems(at), problems(at)
    with catalog.session() as s:
        d = s.scalars(select(InputDesign).order_by(InputDesign.id.desc())).first()
        assert d.kind == "doublet" and s.get(TestPoint, tp).input_design_id == d.id
        assert len(d.signal["time"]) == len(d.signal["signals"]["de"])


def test_testpoints_status_counts_and_click_through(populated) -> None:
    from ftdb.testpoints import coverage, coverage_summary

    cat, ids = populated
    at = page("testpoints").run()
    assert not problems(at)
    metrics = {m.label: int(m.value) for m in at.metric}
    assert metrics == coverage_summary(coverage(cat, ids.campaign_id))
    tp = ids.test_point_ids[0]
    at.selectbox(key="tp_pick").set_value(tp)
    [b for b in at.button if b.label == "Show its maneuvers"][0].click().run()
    assert at.session_state["open_test_point"] == tp


def test_a_failing_query_shows_a_message_not_a_traceback(populated, monkeypatch) -> None:
    from app.dashboard import data

    def boom(*_a, **_k):
        raise RuntimeError("disk on fire\nsecond line")

    monkeypatch.setattr(data, "polars", boom)
    at = page("polars").run()
    assert not at.exception
    assert [e.value for e in at.error] == [
        "This page could not be drawn: RuntimeError: disk on fire"
    ]


def test_uninitialised_catalog_is_a_clear_message(settings_env: str) -> None:
    at = page("overview").run()
    assert not at.exception
    assert "ftdb init" in at.error[0].value


def test_ingest_page_uploads_a_file_through_the_pipeline(catalog: Catalog) -> None:
    pytest.importorskip("ingest.pipeline")
    catalog.add_aircraft(sample.AIRCRAFT)
    lines = ["time,alpha,q", "s,deg,deg/s"]
    lines += [f"{k * 0.02:.2f},{0.1 * k % 3:.3f},{0.05 * k % 2:.3f}" for k in range(500)]
    at = page("ingest").run()
    at.file_uploader(key="ig_files").set_value(("t1.csv", "\n".join(lines).encode(), "text/csv"))
    at.selectbox(key="ig_aircraft").set_value("demo-jet")
    at.text_input(key="ig_sortie").set_value("T1")
    [b for b in at.button if b.label == "Ingest"][0].click().run()
    assert not problems(at), problems(at)
    result = at.dataframe[0].value
    assert list(result["status"]) == ["ingested"] and result["channels"].iloc[0] == 2
    with catalog.session() as s:
        flight = s.scalars(select(Flight).where(Flight.sortie == "T1")).one()
        assert len(flight.records) == 1 and flight.records[0].duration == pytest.approx(9.98)


def test_compatibility_without_stored_signals_shows_the_measured_ones(catalog: Catalog) -> None:
    from ftdb.models import CheckResult

    ids = sample.fill(catalog, n_flights=1, n_maneuvers=5, n_runs=1)
    with catalog.session() as s:
        mid = s.scalars(select(Maneuver.id).where(Maneuver.record_id == ids.record_ids[0])).first()
        row = CheckResult(
            record_id=ids.record_ids[0], maneuver_id=mid, name="compatibility", verdict="pass",
            figures={"parameters": [{"name": "b_alpha", "value": 0.001, "std_error": 1e-4,
                                     "unit": "rad", "channel": "alpha_vane"}]},
        )  # fmt: skip
        s.add(row)
        s.flush()
        cid = row.id
    at = page("checks").run()
    at.selectbox(key="ck_comp").set_value(cid).run()
    assert not problems(at), problems(at)
    assert any("were not stored" in i.value for i in at.info)
    layout = json.loads(at.get("plotly_chart")[-1].proto.spec)["layout"]
    titles = {v["title"]["text"] for k, v in layout.items() if k.startswith("yaxis")}
    assert {"alpha [deg]", "vtas [m/s]"} <= titles


def test_modes_and_levels_in_the_derivatives_job_layout(catalog: Catalog) -> None:
    from ftdb.models import AnalysisRun, Estimate

    result = {  # the layout of analysis.jobs.derivatives (analysis.modal), values from a run
        "iterations": 12, "cost": 41.0, "start_method": "equation error",
        "correlation": [[1.0, -0.6], [-0.6, 1.0]],
        "fit": {"maneuver 1": {"tic": {"alpha": 0.05, "q": 0.08},
                               "r_squared": {"alpha": 0.99, "q": 0.97}}},
        "modes": {"levels": {"short_period_damping": 1, "cap": 2}, "hq_class": "II",
                  "category": "A", "cap": 0.6, "n_alpha": 26.1,
                  "short_period": {"omega_n": 3.97, "zeta": 0.51, "time_constant": None,
                                   "period": 1.84, "time_to_half": 0.34, "time_to_double": None}},
    }  # fmt: skip
    with catalog.session() as s:
        run = AnalysisRun(kind="derivatives", method="oe", model="short_period", result=result,
                          status="done")  # fmt: skip
        run.estimates = [
            Estimate(parameter="Cma", value=-0.9, std_error=0.02),
            Estimate(parameter="Cmq", value=-11.0, std_error=0.5),
        ]
        s.add(run)
    at = page("estimates").run()
    assert not problems(at), problems(at)
    tables = [d.value for d in at.dataframe]
    modes = next(t for t in tables if "ω_n [rad/s]" in t.columns)
    assert list(modes["mode"]) == ["short_period"] and modes["ζ [-]"].iloc[0] == 0.51
    levels = next(t for t in tables if "criterion" in t.columns)
    assert dict(zip(levels["criterion"], levels["level"], strict=True)) == result["modes"]["levels"]
    assert any("(worst criterion): 2" in m.value for m in at.markdown)
    fit = next(t for t in tables if "tic" in t.columns)
    assert fit.loc[("maneuver 1", "q"), "tic"] == 0.08
