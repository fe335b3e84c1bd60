"""Diagnostics and both error bounds on a derivatives run: a clean 6-DOF short-period fit ends
``done``; the same data with a deliberately wrong model ends ``warn`` with the reasons, both
bounds per estimate and the checks in ``ftdb runs show``, and is listed by
``ftdb runs list --status warn``."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.runs import list_runs, run_summary  # noqa: E402
from tests.catalog_fill import add_maneuver_record  # noqa: E402
from tests.cli_run import run_cli  # noqa: E402
from tests.test_estimation_job import (  # noqa: E402
    UNITS,
    _definition,
    noisy_short_period,
    short_period_fixed,
)


@pytest.fixture
def one_maneuver(catalog):
    catalog.add_aircraft(_definition())
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    t, ch = noisy_short_period(ac, tp, t0=1.0, dt=0.5, duration=8.0, seed=0, noise_seed=3)
    add_maneuver_record(catalog, "ftdb-light", "S0", t, ch, UNITS, "short_period")
    return catalog, ac.aero_for("clean")


def test_clean_fit_is_done_and_a_wrong_model_warns(one_maneuver, capsys):
    catalog, aero = one_maneuver
    fixed = short_period_fixed(aero)
    good = run_summary(catalog, run_derivatives(catalog, [1], fixed=fixed).run_id)
    checks = good["result"]["diagnostics"]["checks"]
    assert good["status"] == "done", good["result"].get("warnings")
    assert {"whiteness", "tic", "std_error_ratio", "stability"} <= set(checks)
    assert good["result"]["std_error_reported"] == "corrected"  # oe: coloured-residual bound
    for e in good["estimates"]:
        assert e["std_error_is"] == "corrected" and e["std_error_corrected"] == e["std_error"]
        assert e["std_error_plain"] > 0
    # Cmq a third of its value: the fit converges, but residuals are coloured
    bad_id = run_derivatives(catalog, [1], fixed={**fixed, "Cmq": aero.Cmq / 3}).run_id
    bad = run_summary(catalog, bad_id)
    assert bad["status"] == "warn"
    assert any(w.startswith("whiteness:") for w in bad["result"]["warnings"])
    assert bad["estimates"] and all(e["std_error_corrected"] for e in bad["estimates"])
    assert [r["id"] for r in list_runs(catalog, status="warn")] == [bad_id]
    code, out, err = run_cli(capsys, "runs", "show", str(bad_id))
    assert code == 0, err
    assert "fit diagnostics" in out and "warning: whiteness" in out and "se_corrected" in out
    code, out, err = run_cli(capsys, "runs", "list", "--status", "warn", "--json")
    assert code == 0, err
    assert [r["id"] for r in json.loads(out)] == [bad_id]
    fix = ",".join(f"{k}={v}" for k, v in {**fixed, "Cmq": aero.Cmq / 3}.items())
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--fix", fix)
    assert code == 0, err
    assert "corrected sd" in out and "warning (run status warn): whiteness" in out


def test_equation_error_run_reports_corrected_bounds(one_maneuver):
    catalog, _ = one_maneuver
    run = run_summary(catalog, run_derivatives(catalog, [1], method="ee").run_id)
    assert run["result"]["std_error_reported"] == "corrected"
    for e in run["estimates"]:
        assert e["std_error_is"] == "corrected" and e["std_error_corrected"] == e["std_error"]
        assert e["std_error_plain"] > 0
    assert "whiteness" in run["result"]["diagnostics"]["checks"]


def test_filter_error_diagnostics_without_corrected_bounds():
    """Filter error (no corrected bound): innovations' whiteness and TIC, correlation and
    bounds are checked; the bound ratio is skipped, and the reported bound is the plain one."""
    import numpy as np

    from analysis.estimation.fit_quality import fit_quality
    from analysis.jobs.derivatives_checks import bounds_and_diagnostics, estimate_extra

    rng = np.random.default_rng(0)
    z = np.sin(np.linspace(0, 20, 500))[:, None]
    quality = (fit_quality(z, z + 0.01 * rng.standard_normal(z.shape)),)
    sd = {"a": 1.0, "b": 2.0}
    res = SimpleNamespace(names=("a", "b"), correlation=np.eye(2), std_errors=sd, quality=quality)
    out = bounds_and_diagnostics("fem", res=res, model=SimpleNamespace(outputs=("x",)))
    checks = out["diagnostics"]["checks"]
    assert out["std_errors_corrected"] == {} and out["std_error_reported"] == "plain"
    assert checks["std_error_ratio"]["status"] == "skipped"
    assert checks["whiteness"]["status"] == "pass" and checks["correlation"]["status"] == "pass"
    assert estimate_extra(out, "a") == {"std_error_plain": 1.0, "std_error_corrected": None,
                                        "std_error_is": "plain"}  # fmt: skip


def test_batch_counts_done_runs_that_warn():
    from analysis.jobs.batch import BatchItem, BatchResult

    items = (BatchItem(1, "done", 1), BatchItem(2, "done", 2, warnings=("tic: TIC 0.4",)),
             BatchItem(3, "failed", 3, "EstimationError: no de"))  # fmt: skip
    res = BatchResult(items, "short_period", "oe", 1, 1.0)
    assert (res.n_done, res.n_warn, res.n_failed) == (2, 1, 1)
    assert res.to_dict()["warn"] == 1
