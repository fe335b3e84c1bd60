"""ftdb.estimates: estimates across runs with their flight conditions, on the quick demo.

Truth is the catalog itself, read another way (run_summary and the maneuver query)."""

from __future__ import annotations

import pytest

from ftdb.catalog import Catalog, RequestError
from ftdb.estimates import ESTIMATE_COLUMNS, estimates_frame, runs_frame
from ftdb.query import ManeuverFilter, query_maneuvers
from ftdb.runs import list_runs, run_summary
from ftdb.settings import load_settings


@pytest.fixture(scope="module")
def cat(demo_catalog):
    c = Catalog(load_settings(url=demo_catalog.url, data=demo_catalog.data))
    yield c
    c.close()


def test_rows_match_run_summaries_and_maneuver_conditions(cat) -> None:
    df = estimates_frame(cat, status=None)
    assert tuple(df.columns) == ESTIMATE_COLUMNS and len(df) > 0
    mans = query_maneuvers(cat, ManeuverFilter(), with_runs=False).set_index("id")
    for run_id, rows in df.groupby("run_id"):
        summary = run_summary(cat, int(run_id))
        assert sorted(rows["parameter"]) == sorted(e["parameter"] for e in summary["estimates"])
        ids = tuple(i["maneuver_id"] for i in summary["inputs"])
        assert all(m == ids for m in rows["maneuvers"])
        assert rows["status"].eq(summary["status"]).all()
        own = mans.loc[list(ids)]
        assert rows["mach"].iloc[0] == pytest.approx(own["mach"].mean(), rel=1e-12)
        assert rows["altitude"].iloc[0] == pytest.approx(own["altitude"].mean(), rel=1e-12)
        assert rows["alpha"].iloc[0] == pytest.approx(own["alpha_trim"].mean(), rel=1e-12)
        assert set(rows["aircraft"]) == set(own["aircraft"])


def test_filters(cat) -> None:
    light = estimates_frame(cat, aircraft="ftdb-light", status=None)
    every = estimates_frame(cat, status=None)
    assert len(light) == int((every["aircraft"] == "ftdb-light").sum()) > 0
    assert set(light["aircraft"]) == {"ftdb-light"}
    cma = estimates_frame(cat, parameter=["Cma", "Cmq"], model="short_period", status=None)
    assert set(cma["parameter"]) == {"Cma", "Cmq"} and set(cma["model"]) == {"short_period"}
    done = estimates_frame(cat, status="done")
    assert set(done["status"]) <= {"done"} and len(done) < len(every)
    polar = estimates_frame(cat, kind="polar")
    assert (polar["mach_lo"] <= polar["mach"]).all() and (polar["mach"] < polar["mach_hi"]).all()
    with pytest.raises(RequestError, match="ftdb-jet"):
        estimates_frame(cat, aircraft="no-such-jet")


def test_runs_frame_is_list_runs(cat) -> None:
    frame = runs_frame(cat)
    rows = list_runs(cat)
    assert list(frame.index) == [r["id"] for r in rows]
    assert list(frame["status"]) == [r["status"] for r in rows]
