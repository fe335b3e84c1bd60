"""`ftdb analyze derivatives` on an unstable aircraft (Cma = +0.08 per rad: alpha diverges
from 0.05 to about 0.3 rad in 6 s): stabilised output error with its gain and filter error
run from the CLI and come within 2 standard errors of truth. Truth: the estimation model's
own simulation (``tests.analyze_sim``), white noise 0.1 deg, 0.1 deg/s, 50 Hz."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ftdb.runs import run_summary
from tests.analyze_sim import TRUTH, UNITS, definition, fly, within
from tests.catalog_fill import add_maneuver_record
from tests.cli_run import run_cli

UNSTABLE = {**TRUTH, "Cma": 0.08}


@pytest.fixture
def unstable(catalog):
    catalog.add_aircraft(definition())
    t, ch = fly(UNSTABLE, seed=21, duration=6.0, rate=50.0, amplitude=0.01, x0=(0.05, 0.0))
    ch.pop("qdot")
    assert np.ptp(ch["alpha"]) > 0.2  # the divergence the data show
    add_maneuver_record(catalog, "ftdb-light", "U1", t, ch, UNITS, "short_period")
    return catalog


@pytest.mark.parametrize(
    ("method", "extra"),
    [("soe", ("--gain", "alpha=3,q=5")), ("fem", ("--max-iter", "40"))],
)
def test_unstable_aircraft_by_soe_and_fem(unstable, capsys, method, extra):
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--method", method,
                             *extra, "--json")  # fmt: skip
    assert code == 0, err
    res = json.loads(out)
    assert not within(res["estimates"], res["std_errors"], UNSTABLE)
    assert res["estimates"]["Cma"] > 0
    controls = run_summary(unstable, res["run_id"])["parameters"]["controls"]
    if method == "soe":
        assert controls["gain"] == [3.0, 5.0]
    else:
        assert controls["max_iter"] == 40
