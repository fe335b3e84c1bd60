"""Consider covariance of least squares (equation error, stepwise regression) against known
truth: a term fixed at a prediction that is off the truth by a draw of its stated 1-sigma.

The linear model as a textbook writes it (Klein & Morelli 2006, ch. 5):
z = th0 + th1 x1 + th2 x2 + c xc + v, with c fixed at c_pred = c + dc, dc ~ N(0, sigma_c):
th_hat = (X'X)^-1 X'(z - xc c_pred) moves by S dc, S = -(X'X)^-1 X'xc. Over draws of the noise
and of dc the estimates scatter by sqrt(SE_noise^2 + (S sigma_c)^2), the consider SE; the
noise-only SE is too small. Monte Carlo over ``DRAWS`` seeds: the sample standard deviation
of ``DRAWS`` normal draws is within 3.5 % (1/sqrt(2 DRAWS)) of the true one at 1 sigma;
tolerance ``TOL`` (12 %, about 3.4 sigma).
"""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import EstimationError
from analysis.estimation.regression import FixedTerm, least_squares
from analysis.estimation.stepwise import stepwise_regression

DRAWS = 400
TOL = 0.12
N = 400
TRUTH = {"th0": 0.5, "th1": 2.0, "th2": -1.0}
C_TRUE, SIGMA_C, NOISE = 1.5, 0.3, 0.05


def _design(orth: float = 0.05) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Regressors x1, x2 and the fixed term's xc = 0.8 x1 + ``orth`` sin(5.3 t): dc moves th1;
    the part of xc outside the regressors' span (``orth``) goes into the residuals."""
    t = np.linspace(0.0, 8.0, N)
    x1 = np.sin(1.3 * t) + 0.3 * np.sin(3.1 * t)
    x2 = np.cos(0.7 * t)
    xc = 0.8 * x1 + orth * np.sin(5.3 * t)
    return {"th0": np.ones(N), "th1": x1, "th2": x2}, xc


def _truth_z(cols: dict[str, np.ndarray], xc: np.ndarray) -> np.ndarray:
    return sum(TRUTH[k] * cols[k] for k in TRUTH) + C_TRUE * xc


def _ar1(rng: np.random.Generator, rho: float) -> np.ndarray:
    """AR(1) noise of stationary standard deviation NOISE."""
    e = rng.normal(0.0, NOISE * np.sqrt(1 - rho**2), N)
    v = np.empty(N)
    v[0] = rng.normal(0.0, NOISE)
    for i in range(1, N):
        v[i] = rho * v[i - 1] + e[i]
    return v


def _monte_carlo(fit, rho: float = 0.0, orth: float = 0.05):
    """Estimates, reported SEs and noise-only SEs over DRAWS draws of noise and dc."""
    cols, xc = _design(orth)
    z0 = _truth_z(cols, xc)
    est, sd, sd_noise = [], [], []
    for seed in range(DRAWS):
        rng = np.random.default_rng(seed)
        v = rng.normal(0.0, NOISE, N) if rho == 0 else _ar1(rng, rho)
        c_pred = C_TRUE + SIGMA_C * rng.standard_normal()
        z = z0 + v - c_pred * xc  # the fixed term moved to the measured side at c_pred
        r = fit(z, cols, {"c": FixedTerm(xc, c_pred, SIGMA_C)})
        est.append(r.estimates)
        sd.append(r.std_errors)
        sd_noise.append(r.std_errors_noise)
    return np.array(est), np.array(sd), np.array(sd_noise), r


def _ls_white(z, cols, cons):
    return least_squares(z, cols, colored=False, consider=cons)


def test_consider_se_matches_the_scatter_over_fixed_term_errors():
    """White noise, plain SEs: the estimates are unbiased; their scatter is the consider SE
    within TOL; the noise-only SE of th1 (which carries dc) is less than half the scatter."""
    est, sd, sd_noise, last = _monte_carlo(_ls_white)
    names = list(last.names)
    scatter = est.std(axis=0, ddof=1)
    for j, k in enumerate(names):
        se = sd[:, j].mean()
        assert abs(est[:, j].mean() - TRUTH[k]) < 4 * se / np.sqrt(DRAWS), k
        assert scatter[j] == pytest.approx(se, rel=TOL), k
    j1 = names.index("th1")
    assert sd_noise[:, j1].mean() < 0.5 * scatter[j1]
    # the added share is exactly (S sigma_c)^2, S from the normal equations
    cols, xc = _design()
    x = np.column_stack([cols[k] for k in names])
    s = -np.linalg.solve(x.T @ x, x.T @ xc)
    added = np.diag(last.covariance) - last.std_errors_noise**2
    np.testing.assert_allclose(added, (s * SIGMA_C) ** 2, rtol=1e-9)
    sens = last.consider.summary(last.names)["c"]["sensitivity"]
    assert sens == {k: pytest.approx(float(s[j]), rel=1e-9) for j, k in enumerate(names)}


def test_consider_composes_with_the_residual_colour_correction():
    """AR(1) residuals (rho 0.5): the corrected noise SE plus the consider share matches the
    scatter within TOL (the fixed term's error is not counted twice); the white noise-only
    SE is below 0.6 of the scatter for every parameter, the corrected noise-only one of th1
    below 0.05 (it misses the fixed term's share)."""
    est, sd, sd_noise, last = _monte_carlo(
        lambda z, cols, cons: least_squares(z, cols, consider=cons), rho=0.5
    )
    scatter = est.std(axis=0, ddof=1)
    white = np.sqrt(np.diag(last.covariance_white))
    for j, k in enumerate(last.names):
        assert scatter[j] == pytest.approx(sd[:, j].mean(), rel=TOL), k
        assert white[j] < 0.6 * scatter[j], k
    j1 = last.names.index("th1")
    assert sd_noise[:, j1].mean() < 0.05 * scatter[j1]
    assert last.consider_share < 0.1


def test_a_fixed_term_outside_the_regressors_span_makes_the_bounds_conservative():
    """xc with a large part outside the regressors' span (orth 0.4): that part of dc xc stays
    in the residuals, s^2 takes it for noise, and the noise part of the bounds grows: th1
    (carried by S dc) still matches the scatter within TOL, th0 and th2 are conservative
    (scatter 0.7-0.95 of the SE), never optimistic; consider_share says so (> 0.25)."""
    est, sd, _, last = _monte_carlo(_ls_white, orth=0.4)
    ratio = est.std(axis=0, ddof=1) / sd.mean(axis=0)
    names = list(last.names)
    assert ratio[names.index("th1")] == pytest.approx(1.0, abs=TOL)
    for k in ("th0", "th2"):
        assert 0.7 < ratio[names.index(k)] < 0.95, k
    assert last.consider_share > 0.25


def test_stepwise_final_fit_carries_the_consider_share():
    """Stepwise regression with a useless candidate x3: th1, th2 enter, x3 does not; the
    final fit's SEs include the consider share and match the scatter (200 draws, 15 %)."""
    cols, xc = _design()
    x3 = np.sin(11.0 * np.linspace(0.0, 8.0, N) + 0.4)
    z0 = _truth_z(cols, xc)
    est, sd = [], []
    for seed in range(200):
        rng = np.random.default_rng(1000 + seed)
        c_pred = C_TRUE + SIGMA_C * rng.standard_normal()
        z = z0 + rng.normal(0.0, NOISE, N) - c_pred * xc
        r = stepwise_regression(z, {"th1": cols["th1"], "th2": cols["th2"], "x3": x3},
                                bias_name="th0", colored=False,
                                consider={"c": FixedTerm(xc, c_pred, SIGMA_C)})  # fmt: skip
        if set(r.selected) != {"th0", "th1", "th2"}:
            continue
        est.append(r.fit.estimates)
        sd.append(r.fit.std_errors)
    assert len(est) > 180  # x3 enters by chance at most in a few percent of draws
    est, sd = np.array(est), np.array(sd)
    names = list(r.fit.names)
    for j, k in enumerate(names):
        assert est[:, j].std(ddof=1) == pytest.approx(sd[:, j].mean(), rel=0.15), k
    assert r.fit.std_errors_noise[names.index("th1")] < 0.5 * est[:, names.index("th1")].std()


def test_consider_refuses_what_cannot_be_right():
    cols, xc = _design()
    z = _truth_z(cols, xc)
    with pytest.raises(EstimationError, match="both fitted and fixed"):
        least_squares(z, cols, consider={"th1": FixedTerm(xc, 1.0, 0.1)})
    with pytest.raises(EstimationError, match="finite sigma >= 0"):
        least_squares(z, cols, consider={"c": FixedTerm(xc, 1.0, -0.1)})
    with pytest.raises(EstimationError, match="both candidates and fixed"):
        stepwise_regression(z, cols, consider={"th1": FixedTerm(xc, 1.0, 0.1)})
    # sigma 0: the plain fit
    r = least_squares(z, cols, consider={"c": FixedTerm(xc, 1.0, 0.0)})
    assert r.consider is None and r.std_errors_noise is None
