"""`ftdb analyze derivatives --model FILE.toml`: the derivatives job runs a model file and
records its path, sha256 and text in the run. Truth: ftdb.sim 6-DOF (ftdb-light clean)
short-period maneuvers, exact flown channels plus seeded noise (tests/test_estimation_job.py)."""

from __future__ import annotations

import hashlib
import json

import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.models import AnalysisRun  # noqa: E402
from tests.catalog_fill import add_maneuver_record  # noqa: E402
from tests.cli_run import run_cli  # noqa: E402
from tests.test_estimation_job import UNITS, _definition, noisy_short_period  # noqa: E402

MODEL = """
name = "light_short_period"
structure = "short_period"
outputs = ["alpha", "q", "az"]
inputs = ["de"]
[coefficients]
CL = { CL0 = "1", CLa = "alpha", CLq = "qhat", CLadot = "alphadot_hat", CLde = "de" }
Cm = { Cm0 = "1", Cma = "alpha", Cmq = "qhat", Cmadot = "alphadot_hat", Cmde = "de" }
[parameters]
CLq = { status = "free", value = 4.0 }
CLadot = "predicted"
Cmadot = "predicted"
"""


@pytest.fixture
def filled(catalog, tmp_path):
    """Two short periods of an aircraft whose configuration gives Iy but not Ix or Iz, with
    the alpha-dot derivatives in its [predicted] table; the model file."""
    ac = sim.get_aircraft("ftdb-light")
    aero = ac.aero_for("clean")
    definition = _definition()
    for k in ("ix", "iz", "ixz"):
        definition["configurations"][0].pop(k)
    definition["predicted"] = {"CLadot": aero.CLadot, "Cmadot": aero.Cmadot}
    catalog.add_aircraft(definition)
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    for i in range(2):
        t, ch = noisy_short_period(ac, tp, t0=2.0, dt=0.45 + 0.1 * i, duration=12.0, seed=i,
                                   noise_seed=10 + i)  # fmt: skip
        add_maneuver_record(catalog, "ftdb-light", f"S{i}", t, ch, UNITS, "short_period")
    path = tmp_path / "light_sp.toml"
    path.write_text(MODEL, encoding="utf-8")
    return catalog, aero, path


def test_job_runs_a_model_file_and_records_it(filled):
    catalog, aero, path = filled
    res = run_derivatives(catalog, "type=short_period", model=str(path))
    for k in ("CLa", "CLde", "Cma", "Cmq", "Cmde"):
        assert res.estimates[k] == pytest.approx(getattr(aero, k), rel=0.05), k
    with catalog.session() as s:
        run = s.get(AnalysisRun, res.run_id)
        params = dict(run.parameters)
    rec = params["model_file"]
    assert rec["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert rec["text"] == MODEL and rec["path"] == str(path)
    assert params["predicted_fixed"] == {"CLadot": aero.CLadot, "Cmadot": aero.Cmadot}


def test_cli_takes_a_model_file(filled, capsys):
    catalog, aero, path = filled
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "type=short_period",
                             "--model", str(path), "--method", "ee", "--json")  # fmt: skip
    assert code == 0, err
    assert "CLde" in json.loads(out)["estimates"]
    bad = path.with_name("bad.toml")
    bad.write_text(MODEL.replace('CLde = "de"', 'CLde = "dr"'), encoding="utf-8")
    code, _, err = run_cli(capsys, "analyze", "derivatives", "-m", "type=short_period",
                           "--model", str(bad))  # fmt: skip
    assert code == 1 and "bad.toml: coefficients.CL.CLde: unknown 'dr'" in err
