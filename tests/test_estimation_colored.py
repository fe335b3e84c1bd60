"""Coloured-residual corrected standard errors (analysis.estimation.colored) against known
answers: a brute-force double sum, the analytic variance of least squares under AR(1) noise,
and output error on white and turbulent (coloured-residual) short-period maneuvers."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import least_squares, output_error
from analysis.estimation.colored import autocovariance, corrected_covariance, lag_sum
from analysis.estimation.synthetic import (
    AIRCRAFT,
    short_period_maneuver,
    turbulent_short_period_maneuver,
)


def test_lag_sum_equals_the_double_sum():
    rng = np.random.default_rng(3)
    n, ny, p, lag = 40, 2, 3, 4
    sw = rng.standard_normal((n, ny, p))
    v = rng.standard_normal((n, ny))
    rvv = autocovariance(v, lag)
    direct = np.zeros((p, p))
    for i in range(n):
        for j in range(n):
            k = j - i
            if abs(k) <= lag:
                r = rvv[k] if k >= 0 else rvv[-k].T
                direct += sw[i].T @ r @ sw[j]
    np.testing.assert_allclose(lag_sum(sw, rvv), direct, rtol=1e-10, atol=1e-12)
    # Rvv(k)[a, b] = 1/N sum_i v_a(i) v_b(i + k)
    assert rvv[2, 0, 1] == pytest.approx(np.sum(v[:-2, 0] * v[2:, 1]) / n, rel=1e-10)


def _ar1(rng, n, rho, sigma):
    e = rng.standard_normal(n) * sigma * np.sqrt(1 - rho**2)
    v = np.empty(n)
    v[0] = rng.standard_normal() * sigma
    for k in range(1, n):
        v[k] = rho * v[k - 1] + e[k]
    return v


@pytest.fixture(scope="module")
def regressors():
    n = 800
    t = np.arange(n) * 0.02
    x = np.column_stack([np.ones(n), np.sin(0.9 * t), np.sign(np.sin(0.4 * t))])
    return t, x


def test_least_squares_ar1_noise_matches_the_analytic_variance(regressors):
    """z = X theta + v, v AR(1) (rho 0.8, sigma 1): Var(theta) = (X'X)^-1 X' Sigma X (X'X)^-1
    with Sigma_ij = rho^|i-j|. Corrected SE within 0.75-1.3 of the truth (median of 6 seeds,
    sampling noise of Rvv); plain SE below 0.6 of it (about sqrt((1-rho)/(1+rho)) = 0.33)."""
    t, x = regressors
    n, rho = x.shape[0], 0.8
    idx = np.arange(n)
    sigma = rho ** np.abs(idx[:, None] - idx[None, :])
    xtx_inv = np.linalg.inv(x.T @ x)
    true_sd = np.sqrt(np.diag(xtx_inv @ x.T @ sigma @ x @ xtx_inv))
    corr, plain = [], []
    for seed in range(6):
        z = x @ np.array([1.0, 0.5, -0.2]) + _ar1(np.random.default_rng(seed), n, rho, 1.0)
        res = least_squares(z, x=x, names=("c", "a", "b"))
        corr.append(res.std_errors / true_sd)
        plain.append(res.std_errors_white / true_sd)
    corr_med, plain_med = np.median(corr, axis=0), np.median(plain, axis=0)
    assert np.all((corr_med > 0.75) & (corr_med < 1.3)), corr_med
    assert np.all(plain_med < 0.6), plain_med


def test_least_squares_white_noise_corrected_equals_plain(regressors):
    """White noise: corrected / plain within 0.85-1.15 for every parameter (median of 6)."""
    t, x = regressors
    ratios = []
    for seed in range(6):
        z = x @ np.array([1.0, 0.5, -0.2]) + np.random.default_rng(10 + seed).standard_normal(
            x.shape[0]
        )
        res = least_squares(z, x=x, names=("c", "a", "b"))
        ratios.append(res.std_errors / res.std_errors_white)
    med = np.median(ratios, axis=0)
    assert np.all((med > 0.85) & (med < 1.15)), med


def test_corrected_covariance_of_one_output_is_the_regression_formula(regressors):
    """The output-error form with S = X, R = s^2 gives the regression's corrected covariance."""
    t, x = regressors
    z = x @ np.array([1.0, 0.5, -0.2]) + _ar1(np.random.default_rng(5), x.shape[0], 0.6, 0.3)
    res = least_squares(z, x=x, names=("c", "a", "b"), max_lag=20)
    s2 = res.s2
    m_inv = s2 * np.linalg.inv(x.T @ x)
    cov, lag = corrected_covariance(m_inv, [x[:, None, :]], [res.residuals[:, None]],
                                    [range(3)], np.array([[1 / s2]]), max_lag=20)  # fmt: skip
    assert lag == 20
    np.testing.assert_allclose(cov, res.covariance, rtol=1e-9)


@pytest.fixture(scope="module")
def fits():
    """8-s maneuvers, CL0 and Cm0 fixed at the truth so every output's bias can be free (the
    model then matches the data up to the noise, or the turbulence)."""
    white, model, truth = short_period_maneuver(np.random.default_rng(1), duration=8.0)
    turb, _, _ = turbulent_short_period_maneuver(np.random.default_rng(1), duration=8.0)
    model = model.with_parameters(fixed={"CL0": truth["CL0"], "Cm0": truth["Cm0"]})
    return [output_error(model, m, AIRCRAFT, bias_free=True) for m in (white, turb)]


def test_output_error_white_residuals_corrected_equals_plain(fits):
    """White measurement noise only: corrected / plain within 0.85-1.15 for every parameter
    and a residual autoregression of low order (AIC; 0 for strictly white residuals). Was
    0.75-1.2 and a lag window >= 5 with Morelli's banded sum, whose fitted residuals' negative
    lag sum put it 5-18 % below 1; the autoregressive correction is 0-7 % below here."""
    res = fits[0]
    ratio = np.array([res.std_errors_corrected[k] / res.std_errors[k] for k in res.names])
    assert np.all((ratio > 0.85) & (ratio < 1.15)), dict(zip(res.names, ratio, strict=True))
    assert res.correction_lag <= 3


def test_output_error_coloured_residuals_corrected_are_larger(fits):
    """Turbulence (0.5 deg gust, 0.5 s correlation time): the residuals are coloured and the
    corrected bounds of the pitch derivatives at least 1.5 x the Cramer-Rao bounds."""
    res = fits[1]
    for k in ("Cma", "Cmq", "Cmde", "CLa"):
        assert res.std_errors_corrected[k] > 1.5 * res.std_errors[k], k
    assert res.covariance_corrected.shape == (len(res.names), len(res.names))
    assert np.all(np.diag(res.covariance_corrected) > 0)
