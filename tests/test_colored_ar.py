"""Building blocks of the autoregressive coloured-residual correction
(``analysis.estimation.colored``) against exact answers: the FFT block-Toeplitz sum against
the brute-force double sum, the autocovariance recursion against its definition, the
Yule-Walker fit against a known VAR(1), and the fit correction on a case with known truth."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation.colored import (
    autocovariance,
    corrected_covariance,
    lag_sum,
    toeplitz_sum,
    var_autocovariance,
    var_fit,
)


@pytest.mark.parametrize(("n", "lags"), [(50, 50), (50, 7), (33, 20), (65, 3)])
def test_toeplitz_sum_equals_the_banded_double_sum(n, lags):
    rng = np.random.default_rng(n + lags)
    sw = rng.standard_normal((n, 2, 3))
    rvv = autocovariance(rng.standard_normal((n, 2)), lags - 1)
    np.testing.assert_allclose(toeplitz_sum(sw, rvv), lag_sum(sw, rvv), rtol=1e-10, atol=1e-12)


def test_var_autocovariance_follows_the_recursion_and_reproduces_lags_0_to_p():
    rng = np.random.default_rng(2)
    coef = np.array([[[0.6, 0.1], [0.0, 0.4]], [[0.2, 0.0], [0.05, -0.1]]])
    rvv0 = autocovariance(rng.standard_normal((500, 2)).cumsum(0) * 0.01, 2)
    g = var_autocovariance(coef, rvv0, 300)
    np.testing.assert_array_equal(g[:3], rvv0)
    gam = [r.T for r in rvv0]  # Gamma(k) = Rvv(k)'
    for k in range(3, g.shape[0]):
        gam.append(coef[0] @ gam[k - 1] + coef[1] @ gam[k - 2])
    np.testing.assert_allclose(g, np.transpose(gam, (0, 2, 1)), rtol=1e-12, atol=1e-15)
    # scalar path (lfilter) against the same recursion
    g1 = var_autocovariance(coef[:, :1, :1], rvv0[:, :1, :1], 300)[:, 0, 0]
    ref = list(rvv0[:, 0, 0])
    for k in range(3, g1.size):
        ref.append(0.6 * ref[k - 1] + 0.2 * ref[k - 2])
    np.testing.assert_allclose(g1, ref, rtol=1e-12, atol=1e-15)


def test_var_fit_recovers_a_var1_and_picks_order_0_for_white_noise():
    """VAR(1) A = [[0.8, 0.1], [0, 0.5]], 20000 samples: coefficients within 0.02 (their
    standard error is about 0.005); white noise: AIC order 0 or 1 (order 1 wins about 16 %
    of the time for 4 extra parameters)."""
    rng = np.random.default_rng(0)
    n, a = 20000, np.array([[0.8, 0.1], [0.0, 0.5]])
    e = rng.standard_normal((n, 2))
    x = np.zeros((n, 2))
    for i in range(1, n):
        x[i] = a @ x[i - 1] + e[i]
    coef, r0 = var_fit(x)
    assert coef.shape[0] >= 1
    np.testing.assert_allclose(coef[0], a, atol=0.02)
    assert np.all(np.abs(coef[1:]) < 0.03)
    np.testing.assert_allclose(r0, autocovariance(x, coef.shape[0]))
    assert var_fit(rng.standard_normal((2000, 2)))[0].shape[0] <= 1


def test_fit_correction_gives_the_dof_correction_for_white_residuals():
    """White residuals, AR order 0: the corrected covariance is s^2 (X'X)^-1 with
    s^2 = v'v / (N - p) (the fit-corrected variance), to 1e-3 (the fixed-point tolerance).
    Seed 3: a draw where AIC picks order 0 (it picks 1-2 in about a third of draws)."""
    rng = np.random.default_rng(3)
    n = 200
    t = np.arange(n) * 0.02
    x = np.column_stack([np.ones(n), t, np.sin(t)])
    xtx_inv = np.linalg.inv(x.T @ x)
    z = rng.standard_normal(n)
    v = z - x @ (xtx_inv @ (x.T @ z))
    coef, _ = var_fit(v)
    assert coef.shape[0] == 0
    cov, order = corrected_covariance(xtx_inv, [x[:, None, :]], [v[:, None]], [range(3)],
                                      np.ones((1, 1)))  # fmt: skip
    assert order == 0
    np.testing.assert_allclose(np.diag(cov), np.diag(v @ v / (n - 3) * xtx_inv), rtol=1e-3)


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method"):
        corrected_covariance(np.eye(1), [np.ones((5, 1, 1))], [np.ones((5, 1))], [[0]],
                             np.eye(1), method="hac")  # fmt: skip


def test_an_unmodelled_offset_is_not_taken_for_white_noise():
    """Residuals with a constant offset the regressors cannot fit (no intercept): the
    autoregression has a root near 1 (0.997 here) and the corrected SE of the slow regressor
    is several times the plain one; it must not fall back to the white-noise bound."""
    n = 400
    t = np.arange(n) * 0.02
    x = np.column_stack([np.sin(t), np.cos(3 * t)])
    z = 0.5 + 0.1 * np.random.default_rng(0).standard_normal(n)
    xtx_inv = np.linalg.inv(x.T @ x)
    v = z - x @ (xtx_inv @ (x.T @ z))
    cov, order = corrected_covariance(xtx_inv, [x[:, None, :]], [v[:, None]], [range(2)],
                                      np.ones((1, 1)))  # fmt: skip
    plain = np.sqrt(np.diag(v @ v / (n - 2) * xtx_inv))
    assert order >= 1
    assert np.sqrt(cov[0, 0]) > 2.0 * plain[0]
