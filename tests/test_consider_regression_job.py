"""The derivatives job by equation error and stepwise regression with terms fixed at the
aircraft's prediction (issue 19): the prediction's 1-sigma is carried into the stored
standard errors by the consider covariance, SE^2 = SE_noise^2 + sum_t (S_t sigma_t)^2, as for
output error; a term the model fixes without a prediction warns. Truth: ftdb.sim 6-DOF
(ftdb-light clean, 1500 m, 60 m/s, 3211 elevator), white sensor noise of the demo sensors."""

from __future__ import annotations

import numpy as np
import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.runs import run_summary  # noqa: E402
from tests.test_derivatives_job_alphadot import _definition, _fly  # noqa: E402

FIXED = ("CLq", "CLadot", "Cmadot")


def _sortie(catalog, predicted: bool = True) -> None:
    catalog.add_aircraft(_definition(predicted))
    _fly(catalog, "S1", 1, 0.35)
    _fly(catalog, "S2", 2, 0.5)


def _check_consider(res, summary) -> dict:
    """The stored consider terms: each predicted-fixed term at its prediction with the
    priors' sigma; every stored SE is sqrt(noise^2 + sum (S sigma)^2) (1e-9)."""
    result, params = summary["result"], summary["parameters"]
    cons, noise = result["consider"], result["std_errors_noise_only"]
    for k in FIXED:
        assert cons[k]["value"] == pytest.approx(params["predicted_fixed"][k], rel=1e-12), k
        assert cons[k]["sigma"] == pytest.approx(params["priors"]["sigma"][k], rel=1e-12), k
    for k, se in res.std_errors.items():
        share = sum((c["sensitivity"].get(k, 0.0) * c["sigma"]) ** 2 for c in cons.values())
        assert se**2 == pytest.approx(noise[k] ** 2 + share, rel=1e-9), k
    return cons


def test_equation_error_job_stores_the_consider_standard_errors(catalog):
    """ee: CLq, CLadot, Cmadot fixed at the prediction and considered; CLde (which a short
    period separates from CLq only through the prediction) gets most of its SE from them,
    Cmq from Cmadot; the estimate rows' corrected SE is the reported one; CLa, CLde, Cma,
    Cmq are within 3 consider SEs of the 6-DOF truth, Cmq not within 3 noise-only SEs (Cmde,
    hardly moved by the fixed terms, is 4.4 SEs off: the equation-error bias of the smoothed
    pitch acceleration, measured -1.092 for -1.122)."""
    _sortie(catalog)
    res = run_derivatives(catalog, "type=short_period", model="short_period", method="ee")
    summary = run_summary(catalog, res.run_id)
    cons = _check_consider(res, summary)
    noise = summary["result"]["std_errors_noise_only"]
    assert set(cons["CLq"]["sensitivity"]) >= {"CLa", "CLde"}
    assert set(cons["Cmadot"]["sensitivity"]) >= {"Cma", "Cmq", "Cmde"}
    assert res.std_errors["CLde"] > 1.5 * noise["CLde"]
    assert res.std_errors["Cmq"] > 1.5 * noise["Cmq"]
    assert res.std_errors_corrected == pytest.approx(res.std_errors, rel=1e-12)
    assert summary["result"]["std_error_reported"] == "corrected"
    rows = {e["parameter"]: e for e in summary["estimates"]}
    assert rows["Cmq"]["std_error"] == pytest.approx(res.std_errors["Cmq"], rel=1e-9)
    assert rows["Cmq"]["std_error_corrected"] == pytest.approx(res.std_errors["Cmq"], rel=1e-9)
    aero = sim.get_aircraft("ftdb-light").aero_for("clean")
    for k in ("CLa", "CLde", "Cma", "Cmq"):
        assert abs(res.estimates[k] - getattr(aero, k)) < 3 * res.std_errors[k], k
    # Cmq carries the prediction's Cmadot error (-8.14 for -7.27): measured -10.8 for -12.4,
    # 1.0 consider SE off and 9 noise-only SEs off
    assert abs(res.estimates["Cmq"] - aero.Cmq) > 3 * noise["Cmq"]


def test_stepwise_job_stores_the_consider_standard_errors(catalog):
    """swr: the final fits carry the same consider share."""
    _sortie(catalog)
    res = run_derivatives(catalog, "type=short_period", model="short_period", method="swr")
    _check_consider(res, run_summary(catalog, res.run_id))


def test_a_fixed_term_without_a_prediction_warns_in_equation_error(catalog):
    """No [predicted]: CLq, CLadot, Cmadot are left out (0), the run warns naming them and
    stores no consider terms."""
    _sortie(catalog, predicted=False)
    res = run_derivatives(catalog, "type=short_period", model="short_period", method="ee")
    text = " ".join(res.warnings)
    assert all(k in text for k in FIXED) and "[predicted] has none" in text
    result = run_summary(catalog, res.run_id)["result"]
    assert "consider" not in result
    assert np.isfinite(list(res.std_errors.values())).all()
