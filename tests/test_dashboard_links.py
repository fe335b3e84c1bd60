"""Permalinks, linked plots and residual diagnostics of the dashboard under AppTest: every
permalink opens what it names and the page writes what is in view back into the URL; unknown
ids and malformed values say so; axis titles carry units in the figure JSON; the residual
autocorrelation, histogram and spectrum agree with known noise; CSV exports hold the plotted
values in the plotted units."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sqlalchemy import select

pytest.importorskip("streamlit")

from app.dashboard import export, plots, residual_plots  # noqa: E402
from ftdb.models import CheckResult, Maneuver, RunInput  # noqa: E402
from tests import test_dashboard_pages as pages  # noqa: E402
from tests.test_dashboard_pages import page, problems  # noqa: E402

_populated_db = pages._populated_db  # the sample catalog, built once for this module


@pytest.fixture
def populated(_populated_db: tuple, monkeypatch: pytest.MonkeyPatch) -> tuple:
    return pages._use(_populated_db, monkeypatch)


def _open(name: str, **params: object):
    at = page(name)
    for key, value in params.items():
        at.query_params[key] = str(value)
    return at.run()


def _layouts(at) -> list[dict]:
    return [json.loads(c.proto.spec)["layout"] for c in at.get("plotly_chart")]


def _titles(layout: dict, prefix: str) -> list[str]:
    keys = sorted((k for k in layout if k.startswith(prefix)), key=lambda k: int(k[5:] or 1))
    return [layout[k].get("title", {}).get("text", "") for k in keys]


def test_every_permalink_opens_what_it_names(populated) -> None:
    cat, ids = populated
    with cat.session() as s:
        mid, rid = s.execute(select(RunInput.maneuver_id, RunInput.run_id).limit(1)).one()
        record = s.scalar(select(Maneuver.record_id).where(Maneuver.id == mid))
    at = _open("estimates", run=ids.run_ids[1])
    assert not problems(at) and at.selectbox(key="es_run").value == ids.run_ids[1]
    at = _open("estimates", run=ids.polar_run_id)  # another run kind: the kind follows
    assert not problems(at) and at.selectbox(key="es_kind").value == "polar"
    assert at.selectbox(key="es_run").value == ids.polar_run_id
    at = _open("polars", run=ids.polar_run_id)
    assert not problems(at) and at.selectbox(key="dp_run").value == ids.polar_run_id
    tp = ids.test_point_ids[2]
    at = _open("testpoints", test_point=tp)
    assert not problems(at) and at.selectbox(key="tp_pick").value == tp
    assert at.query_params["campaign"] == str(ids.campaign_id)
    at = _open("flights", record=record, t0=10, t1=20.5)
    assert not problems(at)
    assert at.selectbox(key="fl_record").value == record
    assert at.slider(key=f"fl_window_{record}").value == (10.0, 20.5)
    assert at.query_params["flight"] == str(at.selectbox(key="fl_flight").value)
    at = _open("maneuvers", maneuver=mid)
    assert not problems(at)
    assert any(h.value.startswith(f"Maneuver {mid}:") for h in at.subheader)
    runs = next(d.value for d in at.dataframe if "open" in d.value.columns and "kind" in d.value)
    assert rid in set(runs["id"]) and f"estimates?run={rid}" in set(runs["open"])
    assert at.multiselect(key="mn_plot_ids").value == [mid]  # its time histories are drawn
    at = _open("maneuvers", test_point=tp)
    assert not problems(at)
    assert any(f"test point {tp}" in m.value for m in at.info)


def test_the_url_follows_what_is_in_view(populated) -> None:
    _, ids = populated
    at = _open("estimates")
    assert at.query_params["run"] == str(ids.run_ids[-1])
    at.selectbox(key="es_run").set_value(ids.run_ids[0]).run()
    assert at.query_params["run"] == str(ids.run_ids[0])
    at.run()  # the link read on the first run does not pull the page back
    assert at.selectbox(key="es_run").value == ids.run_ids[0]
    at = _open("flights")
    rec = at.selectbox(key="fl_record").value
    assert "t0" not in at.query_params  # the whole record: no window in the URL
    at.slider(key=f"fl_window_{rec}").set_value((5.0, 7.0)).run()
    assert (at.query_params["t0"], at.query_params["t1"]) == ("5", "7")


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("estimates", {"run": 99_999}, "Run 99999 (from the link) is not in the catalog"),
        ("polars", {"run": 99_999}, "Polar run 99999 (from the link) is not in the catalog"),
        ("flights", {"record": 99_999}, "Record 99999 (from the link) is not in the catalog"),
        ("flights", {"flight": 99_999}, "Flight 99999 (from the link) is not in the catalog"),
        ("maneuvers", {"maneuver": 99_999}, "Maneuver 99999 (from the link) is not in the"),
        ("maneuvers", {"test_point": 99_999}, "Test point 99999 (from the link) is not in"),
        ("testpoints", {"test_point": 99_999}, "Test point 99999 (from the link) is not in"),
        ("maneuvers", {"maneuver": "abc"}, "maneuver=abc is not a number"),
        ("flights", {"t0": "nan"}, "t0=nan is not a finite number"),
    ],
)
def test_unknown_ids_in_links_say_so(populated, name: str, params: dict, message: str) -> None:
    at = _open(name, **params)
    assert not problems(at), problems(at)
    warnings = [w.value for w in at.warning]
    assert any(message in w for w in warnings), warnings


def test_axis_titles_carry_units_and_subplots_are_linked(populated) -> None:
    at = _open("flights")
    assert not problems(at)
    lay = _layouts(at)[0]
    assert _titles(lay, "yaxis") == ["maneuvers", "alpha [deg]", "q [deg/s]", "de [deg]",
                                     "vtas [m/s]"]  # fmt: skip
    assert lay["xaxis"]["title"]["text"] == "time since record start [s]"
    assert [k for k in lay if k.startswith("xaxis")] == ["xaxis"]  # one time axis: linked zoom
    assert lay["hovermode"] == "x unified" and lay["hoversubplots"] == "axis"
    traces = json.loads(at.get("plotly_chart")[0].proto.spec)["data"]
    lane = [d for d in traces if d.get("name", "").startswith("maneuver (click")]
    assert len(lane) == 1 and len(lane[0]["customdata"]) > 0  # clickable maneuver markers
    at = _open("estimates")
    lays = _layouts(at)
    series = next(x for x in lays if "xaxis2" in x and "residual" in str(x))
    assert series["xaxis2"]["matches"] == "x"  # residual column zooms with the outputs
    ys = _titles(series, "yaxis")
    assert ys == ["alpha [deg]", "residual [deg]", "q [deg/s]", "residual [deg/s]"], ys
    assert not [x for x in lays if "lag [s]" in str(x)]  # one of the two views at a time
    at.segmented_control(key="es_series_view").set_value("Residual diagnostics").run()
    assert not problems(at)
    lays = _layouts(at)
    resid = next(x for x in lays if "lag [s]" in str(x))
    titles = _titles(resid, "xaxis") + _titles(resid, "yaxis")
    assert {"lag [s]", "frequency [Hz]", "q residual [deg/s]", "density [1/(deg/s)]",
            "PSD [(deg/s)²/Hz]", "alpha autocorrelation [-]"} <= set(titles)  # fmt: skip
    for lay in lays:  # every axis of every figure on the page has a title with a unit
        for key, ax in lay.items():
            if key.startswith(("xaxis", "yaxis")) and ax.get("title", {}).get("text"):
                assert (
                    ax["title"]["text"].endswith("]")
                    or "±2σ" in ax["title"]["text"]
                    or (ax["title"]["text"] in ("parameter", "maneuvers"))
                ), ax["title"]["text"]


def test_maneuver_lists_its_checks(populated) -> None:
    cat, _ = populated
    with cat.session() as s:
        m = s.scalars(select(Maneuver).order_by(Maneuver.id.desc()).limit(1)).one()
        s.add(CheckResult(record_id=m.record_id, maneuver_id=m.id, name="compatibility",
                          verdict="pass", message="links-test check", figures={}))  # fmt: skip
        mid = m.id
    at = _open("maneuvers", maneuver=mid)
    assert not problems(at)
    table = next(d.value for d in at.dataframe if "verdict" in d.value.columns)
    assert list(table["message"]) == ["links-test check"]


def test_residual_diagnostics_of_known_noise() -> None:
    rng = np.random.default_rng(7)
    fs, n, sigma = 50.0, 5000, 0.1
    t = np.arange(n) / fs
    white = residual_plots.diagnose(t, rng.normal(0.0, sigma, n))
    assert white["band"] == pytest.approx(1.96 / np.sqrt(n))
    assert white["outside"] < 0.12  # about 5 % of lags for white noise
    variance = np.trapezoid(white["psd"], white["freq"])
    assert variance == pytest.approx(sigma**2, rel=0.05)  # Parseval: PSD integrates to σ²
    assert np.sum(white["density"] * np.diff(white["edges"])) == pytest.approx(1.0)
    assert white["std"] == pytest.approx(sigma, rel=0.05)
    e = rng.normal(0.0, 1.0, n)  # AR(1), phi = 0.8: rho(k) = 0.8**k
    ar = np.zeros(n)
    for i in range(1, n):
        ar[i] = 0.8 * ar[i - 1] + e[i]
    coloured = residual_plots.diagnose(t, ar)
    np.testing.assert_allclose(coloured["acf"][1:4], 0.8 ** np.arange(1, 4), atol=0.04)
    assert coloured["lag"][1] == pytest.approx(1 / fs)
    with pytest.raises(ValueError, match="too few"):
        residual_plots.diagnose(t[:5], ar[:5])


def test_csv_exports_hold_the_plotted_values() -> None:
    t = np.linspace(0.0, 1.0, 11)
    series = {"alpha": {"t": t, "y": 0.1 * t, "unit": "rad"},
              "vtas": {"t": t[::2], "y": 100 + t[::2], "unit": "m/s"}}  # fmt: skip
    frame = pd.read_csv(io.StringIO(export.series_csv(series)))
    assert list(frame.columns) == ["time [s]", "alpha [deg]", "vtas [m/s]"]
    np.testing.assert_allclose(frame["alpha [deg]"], np.degrees(0.1 * t), rtol=1e-8)
    assert frame["vtas [m/s]"].isna().sum() == 5  # blank where the slower channel has none
    fig = plots.time_histories(series)
    np.testing.assert_allclose(fig.data[0].y, frame["alpha [deg]"], rtol=1e-8)
    pairs = [{"output": "q", "measured": t, "model": 0.9 * t, "residual": 0.1 * t}]
    frame = pd.read_csv(io.StringIO(export.pairs_csv(t, pairs, {"q": "rad/s"})))
    assert list(frame.columns) == ["time [s]", "q measured [deg/s]", "q model [deg/s]",
                                   "q residual [deg/s]"]  # fmt: skip
    np.testing.assert_allclose(frame["q residual [deg/s]"], np.degrees(0.1 * t), rtol=1e-8)


def test_the_dashboard_doc_shows_every_page() -> None:
    """docs/dashboard.md shows a screenshot of every page; each is a small 1280x800 PNG."""
    from PIL import Image

    repo = Path(__file__).resolve().parents[1]
    docs = repo / "docs"
    text = (docs / "dashboard.md").read_text()
    shown = re.findall(r"\(images/dashboard/([\w-]+)\.png\)", text)
    # the page keys of main.py's PAGE_LIST (importing main.py would run the app)
    pages = set(re.findall(r'^    \("(\w+)", \w+, "', (repo / "app/dashboard/main.py").read_text(),
                           re.MULTILINE))  # fmt: skip
    assert len(pages) >= 9, pages
    assert pages <= {s.split("-")[0] for s in shown}, pages - set(shown)
    for stem in shown:
        png = docs / "images" / "dashboard" / f"{stem}.png"
        assert png.stat().st_size < 150_000, png
        assert Image.open(png).size == (1280, 800), png
