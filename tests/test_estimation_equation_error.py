"""Equation error, coloured-residual standard errors and stepwise regression against known
truth (Klein & Morelli 2006, ch. 5: least squares, section 5.x residual-autocorrelation
correction of Morelli, section 5.4 stepwise regression with partial F and PSE)."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import EstimationError, equation_error, least_squares
from analysis.estimation.differentiate import smooth_derivative
from analysis.estimation.stepwise import stepwise_regression
from analysis.estimation.synthetic import AIRCRAFT, SHORT_PERIOD_TRUTH, short_period_maneuver


def _smooth_signal(rng, n, corr):
    """Low-pass random signal (AR(1) with coefficient ``corr``), like a flight-data regressor."""
    e = rng.standard_normal(n)
    x = np.zeros(n)
    for k in range(1, n):
        x[k] = corr * x[k - 1] + e[k]
    return x / x.std()


def test_least_squares_recovers_known_coefficients_and_white_se():
    rng = np.random.default_rng(0)
    n = 2000
    x1, x2 = rng.standard_normal(n), rng.standard_normal(n)
    sigma = 0.1
    z = 0.5 + 2.0 * x1 - 1.0 * x2 + sigma * rng.standard_normal(n)
    res = least_squares(z, {"bias": np.ones(n), "a": x1, "b": x2}, colored=False)
    assert res.as_dict() == pytest.approx({"bias": 0.5, "a": 2.0, "b": -1.0}, abs=0.02)
    # theoretical white-noise standard error sigma / sqrt(N) for unit-variance regressors
    assert res.std_errors[1] == pytest.approx(sigma / np.sqrt(n), rel=0.1)
    assert res.s2 == pytest.approx(sigma**2, rel=0.1)
    assert res.r_squared > 0.99
    assert res.f_statistic > 1e4


def test_coloured_residual_se_matches_monte_carlo_scatter():
    """Morelli's correction: corrected SE within 0.5-2x the Monte-Carlo scatter, while the
    conventional s^2 (X'X)^-1 is optimistic by more than 2x for strongly coloured residuals."""
    rng = np.random.default_rng(1)
    n, runs = 600, 120
    x = _smooth_signal(rng, n, 0.95)
    reg = {"bias": np.ones(n), "x": x}
    est, se, se_white = [], [], []
    for _ in range(runs):
        v = 0.05 * _smooth_signal(rng, n, 0.9)
        res = least_squares(1.0 + 3.0 * x + v, reg)
        est.append(res.estimates[1])
        se.append(res.std_errors[1])
        se_white.append(res.std_errors_white[1])
    scatter = np.std(est, ddof=1)
    ratio = np.mean(se) / scatter
    assert 0.5 <= ratio <= 2.0, ratio
    assert np.mean(se_white) / scatter < 0.5


def test_linearly_dependent_regressors_are_named():
    n = 100
    x = np.linspace(0, 1, n)
    with pytest.raises(EstimationError, match=r"\['a', 'b'\]"):
        least_squares(x + 1, {"a": x, "b": 2 * x, "c": np.sin(7 * x)})


def test_equation_error_on_short_period_maneuver():
    man, model, truth = short_period_maneuver(np.random.default_rng(2))
    res = equation_error(model, man, AIRCRAFT)
    assert set(res.regressions) == {"CL", "Cm"}
    # moment derivatives from smoothed pitch acceleration: within 10 % and 5 standard errors
    for k in ("Cma", "Cmde", "CLa"):
        assert res.estimates[k] == pytest.approx(truth[k], rel=0.1), k
    # with the lift equation's CX term missing (no ax channel) CLa carries a small cos^2 bias;
    # the fit itself must be good
    assert res.regressions["CL"].r_squared > 0.9
    assert res.regressions["Cm"].r_squared > 0.8
    # a missing channel is named
    bad = man.with_signals()
    bad = type(man)(man.t, {k: v for k, v in man.signals.items() if k != "q"}, "no_q")
    with pytest.raises(EstimationError, match="'q'"):
        equation_error(model, bad, AIRCRAFT)


def test_smoothed_derivative_of_noisy_sine():
    dt = 0.02
    t = np.arange(0, 10, dt)
    rng = np.random.default_rng(3)
    y = np.sin(2 * t) + 0.002 * rng.standard_normal(t.size)
    d = smooth_derivative(y, dt, window_s=0.2)
    err = np.std(d[20:-20] - 2 * np.cos(2 * t[20:-20]))
    raw = np.std(np.gradient(y, dt)[20:-20] - 2 * np.cos(2 * t[20:-20]))
    assert err < 0.04  # about 0.2 sigma/dt for an 11-sample cubic window
    assert err < raw / 2  # smoothing beats raw differences on noisy data


def test_stepwise_selects_true_terms():
    rng = np.random.default_rng(4)
    n = 1500
    a = _smooth_signal(rng, n, 0.9)
    q = _smooth_signal(rng, n, 0.8)
    de = _smooth_signal(rng, n, 0.7)
    cand = {
        "a": a,
        "q": q,
        "de": de,
        "a2": a**2 - 1,
        "a_de": a * de,
        "junk": rng.standard_normal(n),
    }
    z = 0.1 - 0.7 * a - 3.0 * q - 1.1 * de + 0.02 * rng.standard_normal(n)
    res = stepwise_regression(z, cand)
    assert set(res.selected) == {"bias", "a", "q", "de"}
    fit = res.fit.as_dict()
    assert fit["a"] == pytest.approx(-0.7, rel=0.02)
    assert fit["q"] == pytest.approx(-3.0, rel=0.02)
    assert [h.action for h in res.history] == ["enter"] * 3
    assert res.history[-1].pse < res.history[0].pse


def test_stepwise_needs_consistent_thresholds():
    with pytest.raises(EstimationError, match="f_out"):
        stepwise_regression(np.arange(10.0), {"x": np.arange(10.0)}, f_in=2.0, f_out=4.0)


def test_truth_table_is_stable_short_period():
    # guard against a silently wrong truth table: Cma < 0, Cmq < 0, Cmde < 0 (docs/domain.md s. 6)
    assert SHORT_PERIOD_TRUTH["Cma"] < 0 < SHORT_PERIOD_TRUTH["CLa"]
    assert SHORT_PERIOD_TRUTH["Cmq"] < 0 and SHORT_PERIOD_TRUTH["Cmde"] < 0
