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
    assert not any("were not stored" in i.value for i in at.info)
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
