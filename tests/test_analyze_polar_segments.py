"""`ftdb analyze polar --method model` on a record holding two maneuvers 30 s apart in one
time base: estimated as two segments (never integrated across the jump). Truth: the 6-DOF
roller coaster of ``analysis.polar.simulate`` (ftdb-jet clean), flown twice; CD0 within 3 %
and k within 5 % (the done criteria of tests/test_polar_job.py)."""

from __future__ import annotations

import json

import numpy as np

from analysis.polar.simulate import simulate_6dof_maneuver
from ftdb.runs import run_summary
from tests.catalog_fill import add_maneuver_record
from tests.cli_run import run_cli
from tests.test_polar_job import UNITS, _aircraft_definition

GAP = 30.0  # [s]


def test_polar_model_splits_the_jump(catalog, capsys):
    sims = [simulate_6dof_maneuver("roller_coaster", rng=np.random.default_rng(60 + i))
            for i in range(2)]  # fmt: skip
    parts = [{n: getattr(sm.data, n) for n in UNITS if n != "throttle"} for sm in sims]
    for p, sm in zip(parts, sims, strict=True):
        p["thrust"] = np.asarray(sm.clean.thrust, dtype=float)
    t1, t2 = (np.asarray(sm.data.time, dtype=float) for sm in sims)
    t = np.concatenate([t1 - t1[0], t1[-1] - t1[0] + GAP + (t2 - t2[0])])
    ch = {n: np.concatenate([parts[0][n], parts[1][n]]) for n in parts[0]}
    catalog.add_aircraft(_aircraft_definition())
    add_maneuver_record(catalog, "ftdb-jet", "J1", t, ch, {**UNITS, "thrust": "N"},
                        "roller_coaster")  # fmt: skip
    code, out, err = run_cli(capsys, "analyze", "polar", "-m", "1", "--method", "model",
                             "--json")  # fmt: skip
    assert code == 0, err
    res = json.loads(out)
    band = res["bands"][0]
    truth = sims[0]
    assert abs(band["cd0"] / truth.cd0 - 1) < 0.03 and abs(band["k"] / truth.k - 1) < 0.05
    assert run_summary(catalog, res["run_id"])["parameters"]["segments"] == {"1": 2}
    assert band["model"]["converged"]
