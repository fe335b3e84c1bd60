"""Monte Carlo of the coloured-residual standard errors (``benchmarks.colored_monte_carlo``):
scatter of the estimates over the mean reported SE, against the truth 1.

Tolerances: with D draws the sample standard deviation of the estimates has a relative
sampling error of about 1/sqrt(2 D) (6 % at D = 150, 8 % at D = 80), so a correct SE gives
scatter / SE within about +-2.5 of that: 0.85-1.18 (regression, 150 draws) and 0.8-1.25
(output error, 80 draws). The seeds are fixed; the old method (Morelli's banded lag sum) is
checked to fail the same bound at rho 0.8, so the test tells the two apart.
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.colored_monte_carlo import output_error_mc, regression_mc, segments_mc


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 0.95])
def test_regression_ar_standard_errors_match_the_scatter(rho):
    """z = X theta + AR(1), N = 400, slowly varying regressors, 150 draws."""
    r = regression_mc(rho, draws=150, seed=11)
    assert np.all((r["ar"] > 0.85) & (r["ar"] < 1.18)), r["ar"]
    if rho >= 0.8:  # the plain bound is far off; Morelli's is too small
        assert np.all(r["plain"] > 2.5), r["plain"]
        assert np.median(r["morelli"]) > 1.18, r["morelli"]


def test_three_maneuvers_with_local_unknowns_match_the_scatter():
    """Three 150-sample maneuvers, shared regressors and a per-maneuver intercept, AR(1) rho
    0.8 in each, 100 draws (sampling error 7 %): every unknown within 0.82-1.22."""
    r = segments_mc(0.8, draws=100, seed=2)
    assert np.all((r["ar"] > 0.82) & (r["ar"] < 1.22)), r["ar"]
    assert np.median(r["morelli"]) > 1.15, r["morelli"]


def test_output_error_ar_standard_errors_match_the_scatter():
    """Linear short period, A and B unknown, AR(1) rho 0.8 on both outputs, 80 draws (two
    Gauss-Newton steps from the truth: converged to well within the scatter)."""
    r = output_error_mc(0.8, draws=80, seed=5, iters=2)
    assert np.all((r["ar"] > 0.8) & (r["ar"] < 1.25)), r["ar"]
    assert np.all(r["plain"] > 2.0), r["plain"]
