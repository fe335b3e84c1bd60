"""The checks page's joint tab on real joint results: two ingested simulated flights (known
sensor errors, tests/ingest_fixtures.py: alpha bias 0.02 rad in both), fitted jointly with
the vanes per flight; the page lists each flight's estimates with bounds and plots the
trend across the two flights."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("streamlit")
from streamlit.testing.v1 import AppTest  # noqa: E402

from ingest.compatibility import run_joint  # noqa: E402
from ingest.pipeline import ingest_path  # noqa: E402
from tests.ingest_fixtures import AIRCRAFT, write_flight  # noqa: E402


def test_joint_tab_shows_sensor_errors_per_flight(catalog, tmp_path: Path) -> None:
    catalog.add_aircraft(AIRCRAFT)
    ids = []
    for k in range(2):
        csv, prof, _ = write_flight(tmp_path / f"f{k}", name=f"flight{k}", duration=30.0,
                                    seed=k, errors={"alpha_bias": 0.02})  # fmt: skip
        sidecar = {"aircraft": AIRCRAFT["name"], "sortie": f"S-{k}", "maneuvers": [
            {"t_start": 1.0, "t_end": 15.0, "type": "multisine"},
            {"t_start": 15.0, "t_end": 29.0, "type": "multisine"}]}  # fmt: skip
        csv.with_name(csv.stem + ".flight.json").write_text(json.dumps(sidecar))
        res = ingest_path(catalog, csv, profile=prof)
        assert res.status == "ingested", res.error
        ids.append(int(res.record_id))
    run = run_joint(catalog, record_ids=ids, profile=prof, sharing={"vanes": "flight"})
    vanes = [c for c in run.checks if c["group"] == "vanes"]
    assert len(vanes) == 2
    at = AppTest.from_string(
        "from app.dashboard.views.checks import render\nrender()", default_timeout=60
    ).run()
    assert not at.exception, [e.value for e in at.exception]
    at.selectbox(key="ck_joint_param").set_value("alpha_bias").run()
    assert not at.exception
    table = next(d.value for d in at.dataframe if "flights" in d.value.columns)
    rows = table[table["parameter"] == "alpha_bias"]
    assert sorted(rows["flights"]) == ["S-0", "S-1"]
    for _, r in rows.iterrows():  # degrees on the page
        assert abs(r["value"] - np.degrees(0.02)) < 3 * r["std_error"]
    spec = json.loads(at.get("plotly_chart")[0].proto.spec)
    assert list(spec["data"][0]["x"]) == ["S-0", "S-1"]
