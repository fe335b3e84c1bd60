"""`ftdb analyze derivatives` on records whose time base jumps: two maneuvers 30 s apart in
one time base are estimated as two segments (each its own initial states and biases), never
re-spaced over the span; pooled with a maneuver of another record. Truth: the estimation
model's own simulation (``tests.analyze_sim``) with white noise of 0.1 deg, 0.1 deg/s;
estimates within 2 standard errors of truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ftdb.maneuvers import ManeuverSpec, add_maneuvers
from ftdb.models import AnalysisRun, Record
from ftdb.runs import run_summary
from tests.analyze_sim import TRUTH, UNITS, definition, fly, within
from tests.catalog_fill import add_maneuver_record, add_record_with_data
from tests.cli_run import run_cli

GAP = 30.0  # [s] between the two maneuvers of one record


def _two_in_one(catalog, *, second: float = 8.0) -> int:
    """A record with two maneuvers ``GAP`` s apart in one time base (the second lasting
    ``second`` s), catalogued as one short_period maneuver over the whole span."""
    t1, c1 = fly(TRUTH, seed=3, step=0.4, x0=(0.06, 0.0))
    t2, c2 = fly(TRUTH, seed=4, step=0.3, x0=(0.03, 0.02), duration=second)
    t = np.concatenate([t1, t1[-1] + GAP + t2])
    ch = {k: np.concatenate([c1[k], c2[k]]) for k in c1 if k != "qdot"}
    rec = add_record_with_data(catalog, "ftdb-light", "G1", t, ch, UNITS)
    with catalog.session() as s:
        ac = catalog.aircraft(s, "ftdb-light")
        spec = ManeuverSpec(t_start=0.0, t_end=float(t[-1]), type="short_period",
                            configuration_id=ac.configurations[0].id)  # fmt: skip
        add_maneuvers(s, s.get(Record, rec), [spec])
    return rec


def test_jump_is_split_into_segments_and_pooled(catalog, capsys):
    catalog.add_aircraft(definition())
    _two_in_one(catalog)
    t, ch = fly(TRUTH, seed=5, step=0.5, x0=(0.05, -0.01))
    ch.pop("qdot")
    add_maneuver_record(catalog, "ftdb-light", "P2", t, ch, UNITS, "short_period")
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "1,2", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert not within(res["estimates"], res["std_errors"], TRUTH)
    assert set(res["fit"]) == {"maneuver 1 segment 1", "maneuver 1 segment 2", "maneuver 2"}
    params = run_summary(catalog, res["run_id"])["parameters"]
    (seg1, seg2) = params["segments"]["1"]
    assert seg1 == pytest.approx([0.0, t[-1]]) and seg2[0] == pytest.approx(t[-1] + GAP, abs=0.03)
    # the store keeps the jump: the model history of maneuver 1 is not spread over the span
    table = catalog.store.read(res["store_path"]).to_pandas()
    m1 = table[table["maneuver_id"] == 1]
    steps = np.diff(m1["time"].to_numpy(dtype=float) / 1e9)
    assert steps.max() == pytest.approx(GAP + t[1] - t[0], abs=0.03)
    assert np.median(steps) == pytest.approx(t[1] - t[0], rel=1e-6)


def test_short_segment_is_refused(catalog, capsys):
    catalog.add_aircraft(definition())
    _two_in_one(catalog, second=1.0)
    code, _, err = run_cli(capsys, "analyze", "derivatives", "-m", "1")
    assert code != 0
    assert "time base jumps" in err and "segment" in err and len(err.strip().splitlines()) == 1
    with catalog.session() as s:
        assert s.query(AnalysisRun).count() == 0
