"""Fit diagnostics (analysis.estimation.diagnostics): a clean fit passes; a deliberately
wrong model, a fit stopped far from the minimum, an unstable model under plain output error
and correlated or bounded parameters warn, each with its reason."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import equation_error, output_error
from analysis.estimation.diagnostics import (
    CORRELATION_MAX,
    bounds_check,
    correlation_check,
    cost_check,
    diagnose_equation_error,
    diagnose_output_error,
)
from analysis.estimation.stabilized import stabilized_output_error
from analysis.estimation.synthetic import (
    AIRCRAFT,
    SHORT_PERIOD_TRUTH,
    short_period_maneuver,
)

BIAS = ("q", "az")


@pytest.fixture(scope="module")
def clean():
    man, model, truth = short_period_maneuver(np.random.default_rng(1), duration=10.0)
    return man, model, truth, output_error(model, man, AIRCRAFT, bias_free=BIAS)


def _diagnose(res, model, man):
    return diagnose_output_error(res, model=model, maneuvers=[man], aircraft=AIRCRAFT)


def test_clean_fit_passes(clean):
    man, model, _, res = clean
    d = _diagnose(res, model, man)
    assert d.status == "pass", d.warnings
    assert {c.name for c in d.checks} >= {
        "whiteness",
        "tic",
        "conditioning",
        "correlation",
        "bounds",
        "std_error_ratio",
        "stability",
    }
    assert d["cost"].status == "pass" and d["cost"].value["ratio"] < 1.0  # from its EE start
    assert d["stability"].value[man.name] < 0
    assert d.to_dict()["status"] == "pass"


def test_clean_equation_error_passes(clean):
    man, model, _, _ = clean
    d = diagnose_equation_error(equation_error(model, man, AIRCRAFT))
    assert d.status == "pass", d.warnings


def test_wrong_model_warns(clean):
    """Cmq fixed at a third of its true value: coloured residuals, and the corrected
    bounds far above the Cramer-Rao ones."""
    man, model, _, _ = clean
    bad = model.with_parameters(fixed={"Cmq": -4.0})
    d = _diagnose(output_error(bad, man, AIRCRAFT, bias_free=BIAS), bad, man)
    assert d.status == "warn"
    assert d["whiteness"].status == "warn" and "coloured residuals" in d["whiteness"].reason
    assert d["std_error_ratio"].status == "warn"


def test_fit_far_from_the_minimum_warns_on_cost(clean):
    """Started far away and stopped after 2 iterations: det R far above that at the
    equation-error start, and a poor TIC."""
    man, model, _, _ = clean
    start = {"Cma": -0.3, "Cmq": -4.0, "CLa": 3.0, "Cmde": -0.6}
    res = output_error(model, man, AIRCRAFT, bias_free=BIAS, start=start, max_iter=2,
                       raise_on_max_iter=False)  # fmt: skip
    d = _diagnose(res, model, man)
    assert d["cost"].status == "warn" and d["cost"].value["ratio"] > 10
    assert "equation-error start" in d["cost"].reason
    assert res.reference_det_r > 0 and res.det_r > res.reference_det_r


def test_converged_fit_from_a_given_start_passes_the_cost_check(clean):
    man, model, truth, _ = clean
    start = {k: 0.8 * truth[k] for k in ("Cma", "Cmq", "CLa", "Cmde")}
    res = output_error(model, man, AIRCRAFT, bias_free=BIAS, start=start)
    c = _diagnose(res, model, man)["cost"]
    assert c.status == "pass" and c.value["ratio"] <= 1.0


@pytest.fixture(scope="module")
def unstable():
    """Cma +0.3, Cmq -6: a statically unstable short period (eigenvalue about +0.4 1/s,
    doubling in 1.7 s) flown for 6 s."""
    truth = dict(SHORT_PERIOD_TRUTH, Cma=0.3, Cmq=-6.0)
    man, model, _ = short_period_maneuver(np.random.default_rng(2), duration=6.0, truth=truth)
    return man, model


def test_unstable_model_under_plain_output_error_warns(unstable):
    man, model = unstable
    d = _diagnose(output_error(model, man, AIRCRAFT, bias_free=BIAS), model, man)
    s = d["stability"]
    assert s.status == "warn" and "--method soe" in s.reason and "--method fem" in s.reason
    assert s.value[man.name] == pytest.approx(0.40, abs=0.05)


def test_stabilised_output_error_has_no_stability_check(unstable):
    man, model = unstable
    res = stabilized_output_error(model, man, AIRCRAFT, bias_free=BIAS, gain=2.0)
    names = {c.name for c in _diagnose(res, model, man).checks}
    assert "stability" not in names and "std_error_ratio" in names


def test_correlation_and_bounds_checks():
    names = ("Cma", "Cmq", "Cm0")
    corr = np.array([[1.0, -0.97, 0.99], [-0.97, 1.0, 0.2], [0.99, 0.2, 1.0]])
    c = correlation_check(names, corr)
    assert c.status == "warn" and "Cma/Cmq" in c.reason and "Cm0" not in c.reason
    corr[0, 1] = corr[1, 0] = -(CORRELATION_MAX - 0.01)
    assert correlation_check(names, corr).status == "pass"  # Cm0 pairs listed, not judged
    assert bounds_check(("Cmq",)).status == "warn" and bounds_check(()).status == "pass"
    assert cost_check(1.0, float("nan")).status == "skipped"
