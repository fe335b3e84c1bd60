"""The checks page on a real compatibility check: an ingested simulated flight (known sensor
errors, tests/ingest_fixtures.py) whose check stored its measured and reconstructed signals;
the page plots them, and says so when the store file is gone."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import select

pytest.importorskip("streamlit")
from streamlit.testing.v1 import AppTest  # noqa: E402

from ftdb.catalog import Catalog  # noqa: E402
from ftdb.models import CheckResult  # noqa: E402
from ingest.compatibility import run_on_record  # noqa: E402
from ingest.pipeline import ingest_path  # noqa: E402
from tests.ingest_fixtures import write_flight  # noqa: E402


def _checks_page() -> AppTest:
    return AppTest.from_string(
        "from app.dashboard.views.checks import render\nrender()", default_timeout=60
    )


def _problems(at: AppTest) -> list[str]:
    return [str(e.value) for e in at.exception] + [str(e.value) for e in at.error]


@pytest.fixture
def checked(catalog: Catalog, tmp_path: Path) -> tuple[Catalog, int, int]:
    """(catalog, id of the ingest-time check, id of a whole-record check on request)."""
    csv, prof, _ = write_flight(tmp_path / "c", duration=30.0, errors={"alpha_bias": 0.02})
    sidecar = {"maneuvers": [{"t_start": 1.0, "t_end": 29.0, "type": "multisine"}]}
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(sidecar))
    res = ingest_path(catalog, csv, profile=prof, config={"compat": "on"})
    with catalog.session() as s:
        cid = s.scalars(select(CheckResult.id).where(CheckResult.name == "compatibility")).one()
    run = run_on_record(
        catalog, res.record_id, whole_record=True, window_s=15.0, profile=prof,
        fixed={"alpha_scale": 1.0},
    )  # fmt: skip
    return catalog, cid, run.checks[0]["id"]


def _array(y) -> np.ndarray:
    """A plotly trace array (a list, or binary-encoded ``{"dtype", "bdata"}``)."""
    if isinstance(y, dict):
        return np.frombuffer(base64.b64decode(y["bdata"]), dtype=y["dtype"])
    return np.asarray(y, dtype=float)


def _axis_titles(at: AppTest) -> set[str]:
    layout = json.loads(at.get("plotly_chart")[-1].proto.spec)["layout"]
    return {v["title"]["text"] for k, v in layout.items() if k.startswith("yaxis")}


def test_the_stored_signals_are_plotted(checked) -> None:
    catalog, cid, whole_id = checked
    at = _checks_page().run()
    at.selectbox(key="ck_comp").set_value(cid).run()
    assert not _problems(at), _problems(at)
    assert not any("were not stored" in i.value for i in at.info), [i.value for i in at.info]
    picker = at.multiselect(key="ck_sig_pick")
    assert {"alpha_vane", "vtas", "h", "vn"} <= set(picker.options)
    assert set(picker.value) == {"alpha_vane", "beta_vane", "vtas", "phi", "theta"}
    assert {"alpha_vane [deg]", "vtas [m/s]"} <= _axis_titles(at)
    spec = json.loads(at.get("plotly_chart")[-1].proto.spec)
    with catalog.session() as s:
        path = s.get(CheckResult, cid).figures["store_path"]
    stored = catalog.store.read_frame(path)
    model = next(tr for tr in spec["data"] if tr.get("name") == "model")  # first panel: alpha
    np.testing.assert_allclose(
        _array(model["y"]), np.degrees(stored["alpha_vane_reconstructed"]), rtol=1e-12
    )
    # only the chosen signals
    picker.set_value(["h"]).run()
    titles = _axis_titles(at)
    assert "h [m]" in titles and "alpha_vane [deg]" not in titles
    # the whole-record check on request says how it was run
    at.selectbox(key="ck_comp").set_value(whole_id).run()
    assert not _problems(at), _problems(at)
    captions = " ".join(c.value for c in at.caption)
    assert "run on request" in captions and "alpha_scale=1" in captions and "2 windows" in captions


def test_a_missing_store_file_is_a_message(checked) -> None:
    catalog, cid, _ = checked
    with catalog.session() as s:
        catalog.store.delete(s.get(CheckResult, cid).figures["store_path"])
    at = _checks_page().run()
    at.selectbox(key="ck_comp").set_value(cid).run()
    assert not at.exception
    assert any("is missing" in w.value for w in at.warning)


# -- how each check was made: helpers (pure) --------------------------------------------------
DEG = np.pi / 180.0


def _limit_check(name, kind, value, limit, verdict, se=0.001, channel="alpha"):
    return {"name": name, "kind": kind, "channel": channel, "value": value, "std_error": se,
            "limit": limit, "verdict": verdict, "message": ""}  # fmt: skip


FE_FIGURES = {
    "method": "filter_error",
    "method_reason": "auto: segmentation flagged turbulence on the maneuver",
    "turbulence_sigma": 0.7,
    "turbulence_tau": 2.5,
    "filter_iterations": 4,
    "t_start": 10.0,
    "t_end": 40.0,
    "parameters": [
        {"name": "ax_bias", "value": 0.2, "std_error": 0.01, "unit": "m/s^2", "channel": "ax"},
        {"name": "alpha_bias", "value": 0.01, "std_error": 0.02, "unit": "rad", "channel": "alpha"},
        {"name": "beta_scale", "value": 0.97, "std_error": 0.01, "unit": "-", "channel": "beta"},
    ],
    "checks": [
        _limit_check("ax_bias", "bias", 0.2, 0.3, "pass", channel="ax"),  # 67 % of its limit
        _limit_check("alpha_bias", "bias", 0.01, 0.035, "warn", se=0.02),  # 2 sigma > limit
        _limit_check("beta_scale", "scale", -0.03, 0.15, "pass", channel="beta"),
        _limit_check("vtas_rms", "residual_rms", 5.0, 1.0, "fail", channel="vtas"),  # no parameter
    ],
}


def test_the_worst_parameter_is_the_most_severe_then_the_nearest_its_limit() -> None:
    from app.dashboard import compat

    w = compat.worst_parameter(FE_FIGURES)
    assert w["name"] == "alpha_bias" and w["verdict"] == "warn"  # warn beats 67 % that passes
    assert w["ratio"] == pytest.approx(0.01 / 0.035, rel=1e-12)
    # shown in deg: 0.01 rad = 0.573 deg, sigma 0.02 rad = 1.15 deg, 0.035 rad = 2.01 deg
    assert compat.worst_text(w) == "alpha_bias 0.573 deg ± 1.1, limit 2.01 deg (29 %)"
    passing = {**FE_FIGURES, "checks": [c for c in FE_FIGURES["checks"] if c["verdict"] != "warn"]}
    w = compat.worst_parameter(passing)
    assert w["name"] == "ax_bias" and w["ratio"] == pytest.approx(2.0 / 3.0, rel=1e-12)
    assert compat.worst_text(w).startswith("ax_bias 0.2 m/s^2 ± 0.001, limit 0.3 m/s^2 (67 %)")
    scale = {**FE_FIGURES, "checks": [FE_FIGURES["checks"][2]]}
    assert compat.worst_text(compat.worst_parameter(scale)).startswith("beta_scale K − 1 = -0.03")
    assert compat.worst_parameter({"checks": [FE_FIGURES["checks"][3]]}) is None
    assert compat.worst_text(None) == ""


def test_method_and_turbulence_in_words() -> None:
    from app.dashboard import compat

    turb = compat.turbulence(FE_FIGURES, v_mean=150.0)
    assert turb == {"sigma": 0.7, "tau": 2.5, "length": 375.0, "iterations": 4.0}
    assert compat.method_name(FE_FIGURES) == "filter error"
    oe = {"method": "output_error", "method_reason": "auto: no turbulence flag on the maneuver"}
    assert compat.turbulence(oe) == {} and compat.method_name(oe) == "output error"
    assert compat.method_name({}) == "not recorded"  # stored before the method was


def test_a_records_table_has_method_worst_parameter_and_errors() -> None:
    import pandas as pd

    from app.dashboard import compat

    error = "parameters u0, wind_n: these parameters cannot be told apart from the data"
    checks = pd.DataFrame(
        {"id": [5, 6, 7], "maneuver_id": [3, 4, None], "verdict": ["warn", "fail", "pass"]}
    )
    figures = {
        5: FE_FIGURES,
        6: {"error": error, "method": "filter_error", "method_reason": "method=filter_error"},
        7: {"method": "output_error", "method_reason": "whole-record fit: output error"},
    }
    maneuvers = pd.DataFrame({"id": [3, 4], "type": ["dutch_roll", "short_period"]})
    table = compat.record_table(checks, figures, maneuvers)
    assert list(table["maneuver"]) == ["3 dutch_roll", "4 short_period", "whole record"]
    assert list(table["method"]) == ["filter error", "filter error", "output error"]
    assert list(table["error"]) == ["", error, ""]
    assert table["time [s]"].iloc[0] == "10.0–40.0"
    assert table["worst parameter"].iloc[0].startswith("alpha_bias")
    assert table["of limit [%]"].iloc[0] == pytest.approx(28.6)
    assert table["worst parameter"].iloc[1] == "" and pd.isna(table["of limit [%]"].iloc[1])
    assert compat.record_counts(table) == (
        "3 check(s): 1 pass, 1 warn, 1 fail; 2 filter error, 1 output error; 1 could not run"
    )


def test_the_wind_is_read_apart_from_the_signal_pairs() -> None:
    import pandas as pd

    from app.dashboard import compat, queries

    t = np.arange(0.0, 2.0, 0.5)
    frame = pd.DataFrame(
        {"vtas": t + 100, "vtas_reconstructed": t + 100.5, "wind_n_reconstructed": -t,
         "wind_e_reconstructed": 2 * t, "wind_d_reconstructed": 0 * t},
        index=pd.Index(t, name="time"),
    )  # fmt: skip
    got_t, wind = compat.wind_history(frame)
    np.testing.assert_array_equal(got_t, t)
    np.testing.assert_array_equal(wind["e"], 2 * t)
    stats = compat.wind_stats(wind).set_index("axis")
    assert stats.loc["wind east", "mean [m/s]"] == pytest.approx(1.5)
    assert stats.loc["wind east", "std [m/s]"] == pytest.approx(np.std(2 * t))
    _, pairs = queries.series_pairs(frame)
    assert [p["output"] for p in compat.without_wind(pairs)] == ["vtas"]
    assert compat.wind_history(frame[["vtas", "vtas_reconstructed"]]) is None
    assert compat.wind_history(None) is None
    fig = compat.wind_figure(t, wind)
    titles = {v["title"]["text"] for k, v in fig.to_dict()["layout"].items() if "yaxis" in k}
    assert titles == {"wind_n [m/s]", "wind_e [m/s]", "wind_d [m/s]"}


# -- the page on the quick demo (simulated flights through the real ingest) ------------------
@pytest.fixture
def demo_env(demo_catalog, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Catalog:
    """The page's settings pointed at the session's quick demo (read only here)."""
    from ftdb.settings import load_settings

    monkeypatch.setenv("FTDB_URL", demo_catalog.url)
    monkeypatch.setenv("FTDB_DATA", demo_catalog.data)
    monkeypatch.delenv("FTDB_CONFIG", raising=False)
    monkeypatch.chdir(tmp_path)
    cat = Catalog(load_settings(url=demo_catalog.url, data=demo_catalog.data))
    yield cat
    cat.close()


def _compat_rows(cat: Catalog) -> list[CheckResult]:
    with cat.session() as s:
        rows = s.scalars(select(CheckResult).where(CheckResult.name == "compatibility")).all()
        s.expunge_all()
    return list(rows)


def test_a_filter_error_check_shows_its_turbulence_and_wind(demo_env: Catalog) -> None:
    rows = _compat_rows(demo_env)
    fe = [r for r in rows if (r.figures or {}).get("method") == "filter_error"]
    assert fe, "the quick demo has no filter-error check (a turbulent maneuver under auto)"
    check = fe[0]
    fig = check.figures
    at = _checks_page().run()
    at.selectbox(key="ck_comp_record").set_value(check.record_id).run()
    at.selectbox(key="ck_comp").set_value(check.id).run()
    assert not _problems(at), _problems(at)
    assert "**Method: filter error**" in [m.value for m in at.markdown]
    assert f"Why: {fig['method_reason']}" in [c.value for c in at.caption]
    metrics = {m.label: m.value for m in at.metric}
    assert metrics["Turbulence intensity σ"] == f"{fig['turbulence_sigma']:.3g} m/s"
    assert metrics["Gust time constant τ"] == f"{fig['turbulence_tau']:.3g} s"
    assert metrics["Filter iterations"] == str(fig["filter_iterations"])
    # the wind plot holds the stored wind time histories, in m/s
    stored = demo_env.store.read_frame(fig["store_path"])
    spec = json.loads(next(c for c in at.get("plotly_chart") if c.key == "ck_wind").proto.spec)
    traces = {tr["name"]: _array(tr["y"]) for tr in spec["data"]}
    for axis, name in (("n", "wind north"), ("e", "wind east"), ("d", "wind down")):
        np.testing.assert_array_equal(traces[name], stored[f"wind_{axis}_reconstructed"])
    titles = {v["title"]["text"] for k, v in spec["layout"].items() if k.startswith("yaxis")}
    assert titles == {"wind_n [m/s]", "wind_e [m/s]", "wind_d [m/s]"}
    # not also offered as a measured/reconstructed signal
    assert not any(o.startswith("wind_") for o in at.multiselect(key="ck_sig_pick").options)


def test_the_record_summary_has_each_maneuvers_verdict_method_and_worst_parameter(
    demo_env: Catalog,
) -> None:
    rows = _compat_rows(demo_env)
    rid = next(r.record_id for r in rows if (r.figures or {}).get("method") == "filter_error")
    mine = sorted((r for r in rows if r.record_id == rid), key=lambda r: r.id)
    at = _checks_page().run()
    at.selectbox(key="ck_comp_record").set_value(rid).run()
    assert not _problems(at), _problems(at)
    table = next(d.value for d in at.dataframe if "worst parameter" in d.value.columns)
    assert list(table["check"]) == [r.id for r in mine]
    assert list(table["verdict"]) == [r.verdict for r in mine]
    names = {"filter_error": "filter error", "output_error": "output error"}
    assert list(table["method"]) == [names[r.figures["method"]] for r in mine]
    for r, (_, row) in zip(mine, table.iterrows(), strict=True):
        judged = [c for c in r.figures["checks"] if c["kind"] in ("bias", "scale")]
        rank = {"pass": 0, "warn": 1, "fail": 2}
        top = max(judged, key=lambda c: (rank[c["verdict"]], abs(c["value"]) / c["limit"]))
        assert row["worst parameter"].startswith(top["name"] + " ")
        assert row["of limit [%]"] == pytest.approx(
            100 * abs(top["value"]) / top["limit"], abs=0.05
        )
    n = len(mine)
    assert any(c.value.startswith(f"{n} check(s): ") for c in at.caption)


def test_a_check_that_could_not_run_shows_its_error(checked) -> None:
    catalog, cid, _ = checked
    error = "parameters u0, w0, wind_d: these parameters cannot be told apart from the data"
    with catalog.session() as s:
        ok = s.get(CheckResult, cid)
        row = CheckResult(  # the layout ingest/compatibility/step.py stores for a failed run
            record_id=ok.record_id, maneuver_id=ok.maneuver_id, name="compatibility",
            verdict="fail", message=f"compatibility could not run on maneuver 1: {error}",
            figures={"error": error, "method": "filter_error",
                     "method_reason": "method=filter_error (requested)", "run": "request"},
        )  # fmt: skip
        s.add(row)
        s.flush()
        bad = row.id
    at = _checks_page().run()
    table = next(d.value for d in at.dataframe if "worst parameter" in d.value.columns)
    failed = table.set_index("check").loc[bad]
    assert failed["verdict"] == "fail" and failed["method"] == "filter error"
    assert failed["error"] == error and failed["worst parameter"] == ""
    assert table.set_index("check").loc[cid, "error"] == ""
    at.selectbox(key="ck_comp").set_value(bad).run()
    assert not at.exception, [e.value for e in at.exception]
    assert any(w.value == f"The check could not run: {error}" for w in at.warning)
    assert any("were not stored" in i.value for i in at.info)
