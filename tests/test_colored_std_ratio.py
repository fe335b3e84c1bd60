"""The diagnostics' ``std_error_ratio`` (coloured-residual corrected / plain standard error)
is judged on the noise-only standard errors: a large consider share of a fixed term, common
to both, must not pull the ratio toward 1 and hide coloured residuals.

Known truth: z = th0 + th1 x1 + th2 x2 + c xc + v, v AR(1) rho 0.95 (noise-only corrected /
plain about sqrt((1 + rho) / (1 - rho)) = 6 for slowly varying regressors, well above the
warn limit 2), c fixed with a 1-sigma far larger than the noise so that the consider share dominates
every reported standard error (reported ratio near 1).
"""

from __future__ import annotations

import numpy as np

from analysis.estimation.diagnostics import (
    STD_RATIO_MAX,
    consider_variance,
    diagnose_equation_error,
    noise_only,
    result_std_ratio_check,
    std_ratio_check,
)
from analysis.estimation.regression import FixedTerm, least_squares
from analysis.jobs.derivatives_checks import bounds_and_diagnostics

N = 400


def _fit(sigma_c: float):
    t = np.linspace(0.0, 8.0, N)
    x1 = np.sin(0.8 * t)
    cols = {"th0": np.ones(N), "th1": x1, "th2": np.cos(0.5 * t)}
    xc = 0.9 * (cols["th0"] + x1 + cols["th2"])  # moves every estimate
    rng = np.random.default_rng(4)
    v = np.empty(N)
    v[0] = rng.standard_normal() * 0.05
    for i in range(1, N):
        v[i] = 0.95 * v[i - 1] + rng.standard_normal() * 0.05 * np.sqrt(1 - 0.95**2)
    z = 0.5 + 2.0 * x1 - cols["th2"] + v  # c xc already subtracted at the truth
    return least_squares(z, cols, consider={"c": FixedTerm(xc, 1.0, sigma_c)})


def test_large_consider_share_does_not_hide_the_colour_warning():
    r = _fit(sigma_c=5.0)
    # the consider share hides the colour in the reported bounds: judged on them, it passes
    assert np.all(r.std_errors / r.std_errors_white < 1.2)
    assert std_ratio_check(r.std_dict_plain(), r.std_dict()).status == "pass"
    diag = diagnose_equation_error({"Cz": r})
    check = diag["std_error_ratio"]
    assert check.status == "warn", check.reason
    assert check.value["th1"] > STD_RATIO_MAX
    assert "noise only" in check.reason
    # the job's view of the same fit, and without consider terms the same ratio
    job = bounds_and_diagnostics("ee", regressions={"Cz": r})
    assert job["diagnostics"]["checks"]["std_error_ratio"]["status"] == "warn"
    plain_fit = _fit(sigma_c=0.0)
    ratio0 = diagnose_equation_error({"Cz": plain_fit})["std_error_ratio"].value["th1"]
    np.testing.assert_allclose(check.value["th1"], ratio0, rtol=1e-9)


def test_consider_variance_and_noise_only_from_a_summary():
    """Two consider terms on two parameters: added variance sum_k (S_jk sigma_k)^2."""
    summary = {
        "c1": {"value": 0.0, "sigma": 2.0, "sensitivity": {"a": 0.5, "b": -1.0}},
        "c2": {"value": 0.0, "sigma": 1.0, "sensitivity": {"a": 1.5}},
    }
    added = consider_variance(summary)
    assert added == {"a": 1.0 + 2.25, "b": 4.0}
    sd = noise_only({"a": 2.0, "b": 3.0, "c": 1.0}, added)
    np.testing.assert_allclose([sd["a"], sd["b"], sd["c"]], [np.sqrt(0.75), np.sqrt(5.0), 1.0])


def test_result_check_takes_the_consider_share_out_of_both():
    """An estimator result (output-error form): reported plain 1.0, corrected 1.1, of which
    consider variance 0.99 -> noise only 0.1 and sqrt(0.22) = 0.469: ratio 4.69, warn."""

    class Res:
        std_errors = {"Cma": 1.0}
        std_errors_corrected = {"Cma": 1.1}
        extra = {"consider": {"Cmad": {"value": 0.0, "sigma": 0.99**0.5,
                                       "sensitivity": {"Cma": 1.0}}}}  # fmt: skip

    check = result_std_ratio_check(Res())
    assert check.status == "warn"
    np.testing.assert_allclose(check.value["Cma"], np.sqrt(1.21 - 0.99) / 0.1, rtol=1e-9)
