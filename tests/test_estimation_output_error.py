"""Output-error estimation against known truth (data simulated from models with known
derivatives, seeded noise and sensor biases), following the simulation studies of Klein &
Morelli (2006) ch. 6 and Jategaonkar (2015) ch. 4."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import (
    EstimationError,
    Maneuver,
    Parameter,
    linear_model,
    output_error,
    register_model,
    simulate,
)
from analysis.estimation.fit_quality import predict
from analysis.estimation.synthetic import (
    AIRCRAFT,
    lateral_maneuver,
    multistep,
    short_period_maneuver,
)

SP_PRIMARY = ("CLa", "Cma", "Cmq", "Cmde")
LAT_PRIMARY = ("CYb", "Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr")


def test_noise_free_short_period_recovers_truth_to_1e4():
    man, model, truth = short_period_maneuver(noise_scale=0.0)
    res = output_error(model, man, AIRCRAFT, bias_free=False)
    assert res.converged
    for k, v in truth.items():
        assert res.estimates[k] == pytest.approx(v, rel=1e-4), k
    # started from equation error, not from the truth
    assert res.start_method == "equation error"
    assert abs(res.start["Cmq"] / truth["Cmq"] - 1) > 1e-3


def test_noisy_short_period_primary_within_5_percent_and_crb_consistent():
    man, model, truth = short_period_maneuver(np.random.default_rng(11))
    res = output_error(model, man, AIRCRAFT, bias_free=("q", "az"))
    for k in SP_PRIMARY:
        assert res.estimates[k] == pytest.approx(truth[k], rel=0.05), k
        # a 4-sigma band of the Cramer-Rao bound holds for an efficient estimator
        assert abs(res.estimates[k] - truth[k]) < 4 * res.std_errors[k], k
    corr = res.correlation
    assert np.allclose(np.diag(corr), 1.0)
    assert np.all(np.abs(corr) <= 1.0 + 1e-9)
    # estimated measurement noise close to the simulated one (0.1 deg, 0.2 deg/s, 0.05 m/s^2)
    sd = np.sqrt(np.diag(res.r))
    assert sd == pytest.approx([np.radians(0.1), np.radians(0.2), 0.05], rel=0.1)
    q = res.maneuvers[0].quality
    assert np.all(q.tic < 0.1)


def test_two_lateral_maneuvers_primary_within_5_percent():
    rng = np.random.default_rng(5)
    m1, model, truth = lateral_maneuver(rng, name="aileron_first")
    m2, _, _ = lateral_maneuver(rng, name="rudder_first", order="rudder_first")
    model = model.with_parameters(absent=("Cl0", "Cn0"))
    res = output_error(model, [m1, m2], AIRCRAFT, bias_free=("beta", "ay"))
    assert len(res.maneuvers) == 2
    for k in LAT_PRIMARY:
        assert res.estimates[k] == pytest.approx(truth[k], rel=0.05), k
        assert abs(res.estimates[k] - truth[k]) < 4 * res.std_errors[k], k
    # each maneuver has its own initial states and biases; the beta vane bias is 0.2 deg
    for m in res.maneuvers:
        assert m.bias["beta"] == pytest.approx(np.radians(0.2), abs=4 * m.bias_std["beta"])


def test_weakly_identified_direction_reaches_the_likelihood_minimum():
    """With the q and az biases free, CL0, Cm0, x0[q] and both biases nearly span a null
    direction (a constant q offset), identified only by the cos(alpha) in az: the CRB of CL0
    is about its own size. The estimate must still be the maximum-likelihood one, whatever the
    start: from equation error (close to the truth in CL0) and from the truth the estimator
    ends at the same point, within 1 % of a standard error. (A Levenberg-Marquardt step damped
    along that direction once counted as convergence: the estimate then stayed near its start,
    and its Monte-Carlo scatter fell to 0.25x the Cramer-Rao bound for CL0, 0.6x for CLa.)"""
    man, model, truth = short_period_maneuver(np.random.default_rng(0))
    a = output_error(model, man, AIRCRAFT, bias_free=("q", "az"))
    b = output_error(model, man, AIRCRAFT, bias_free=("q", "az"), start=truth)
    assert a.start_method == "equation error"
    assert a.std_errors["CL0"] > 0.3 * truth["CL0"]  # the weak direction is really there
    for k in a.names:
        assert abs(a.estimates[k] - b.estimates[k]) < 0.01 * a.std_errors[k], k
    assert np.linalg.det(a.r) == pytest.approx(np.linalg.det(b.r), rel=1e-6)


def _jategaonkar_sp(values):
    return linear_model(
        "sp_linear_test",
        states=("alpha", "q"),
        inputs=("de",),
        A=[["Z_alpha", 1.0], ["M_alpha", "M_q"]],
        B=[["Z_de"], ["M_de"]],
        values=values,
        units={"Z_alpha": "1/s", "M_alpha": "1/s^2", "M_q": "1/s", "Z_de": "1/s", "M_de": "1/s^2"},
    )


def test_linear_state_space_model_noise_free_and_noisy():
    """Dimensional short-period model of the kind of Jategaonkar (2015) section 4.x."""
    truth = {"Z_alpha": -1.2, "M_alpha": -6.0, "M_q": -2.5, "Z_de": -0.15, "M_de": -10.0}
    model = _jategaonkar_sp({k: 0.8 * v for k, v in truth.items()})
    t = np.arange(0.0, 15.0, 0.02)
    de = multistep(t, 1.0, 0.5, 0.03)
    _, y = simulate(model, Maneuver(t, {"de": de}), values=truth, x0=[0.0, 0.0])
    clean = Maneuver(t, {"de": de, "alpha": y[:, 0], "q": y[:, 1]}, "clean")
    res = output_error(model, clean, bias_free=False, x0_free=False)
    for k, v in truth.items():
        assert res.estimates[k] == pytest.approx(v, rel=1e-4), k
    rng = np.random.default_rng(2)
    noisy = clean.with_signals(
        alpha=y[:, 0] + 0.001 * rng.standard_normal(t.size),
        q=y[:, 1] + 0.002 * rng.standard_normal(t.size),
    )
    res = output_error(model, noisy, bias_free=False)
    for k in ("Z_alpha", "M_alpha", "M_q", "M_de"):
        assert abs(res.estimates[k] - truth[k]) < 4 * res.std_errors[k], k


def test_registered_user_model_is_estimated():
    def f(x, u, p, c):
        return (p["a"] * x[..., 0] + p["b"] * u["de"])[..., None]

    def h(x, xdot, u, p, c):
        return x

    model = register_model(
        "first_order_test",
        f,
        h,
        states=("q",),
        outputs=("q",),
        inputs=("de",),
        parameters=[Parameter("a", "1/s", -1.0), ("b", "1/s", 1.0)],
        replace_existing=True,
    )
    t = np.arange(0.0, 10.0, 0.02)
    de = multistep(t, 1.0, 0.6, 0.05)
    _, y = simulate(model, Maneuver(t, {"de": de}), values={"a": -2.0, "b": 3.0}, x0=[0.0])
    res = output_error(model, Maneuver(t, {"de": de, "q": y[:, 0]}), bias_free=False)
    assert res.estimates["a"] == pytest.approx(-2.0, rel=1e-4)
    assert res.estimates["b"] == pytest.approx(3.0, rel=1e-4)
    assert res.start_method == "model defaults"


def test_missing_channel_is_named():
    man, model, _ = short_period_maneuver(noise_scale=0.0)
    bad = Maneuver(man.t, {k: v for k, v in man.signals.items() if k != "az"}, "no_az")
    with pytest.raises(EstimationError, match="'az'"):
        output_error(model, bad, AIRCRAFT)
    bad = Maneuver(man.t, {k: v for k, v in man.signals.items() if k != "de"}, "no_de")
    with pytest.raises(EstimationError, match="'de'"):
        output_error(model, bad, AIRCRAFT)


def _first_order(name, f):
    def h(x, xdot, u, p, c):
        return x

    return register_model(
        name,
        f,
        h,
        states=("q",),
        outputs=("q",),
        inputs=("de",),
        parameters=[("a", "1/s", -1.0), ("b", "1/s", -1.0), ("k", "1/s", 1.0)],
        replace_existing=True,
    )


def test_unidentifiable_parameters_are_named():
    t = np.arange(0.0, 10.0, 0.02)
    de = multistep(t, 1.0, 0.6, 0.05)
    # a and b enter only as their sum: the information matrix is singular along a - b
    summed = _first_order(
        "sum_test", lambda x, u, p, c: ((p["a"] + p["b"]) * x[..., 0] + p["k"] * u["de"])[..., None]
    )
    _, y = simulate(summed, Maneuver(t, {"de": de}), values={"a": -1.5, "b": -0.5}, x0=[0.0])
    man = Maneuver(t, {"de": de, "q": y[:, 0]}, "m")
    with pytest.raises(EstimationError, match=r"\['a', 'b'\]|\['b', 'a'\]"):
        output_error(summed, man, bias_free=False)
    # a parameter that does not enter the equations has zero sensitivity
    unused = _first_order(
        "unused_test", lambda x, u, p, c: (p["a"] * x[..., 0] + p["k"] * u["de"])[..., None]
    )
    with pytest.raises(EstimationError, match=r"\['b'\] do not influence"):
        output_error(unused, man, bias_free=False)
    # an input that never moves makes its derivative inseparable from the bias terms
    sp, model, _ = short_period_maneuver(noise_scale=0.0)
    flat = sp.with_signals(de=np.full(sp.n, sp["de"][0]))
    with pytest.raises(EstimationError, match="CLde"):  # found by the equation-error start
        output_error(model, flat, AIRCRAFT, bias_free=False)
    with pytest.raises(EstimationError, match="singular.*CLde|singular.*Cmde"):
        output_error(model, flat, AIRCRAFT, bias_free=False, start_method="model")


def test_divergent_start_values_raise():
    man, model, truth = short_period_maneuver(noise_scale=0.0)
    start = dict(truth, Cma=+40.0, Cmq=+60.0)  # violently unstable start model
    with pytest.raises(EstimationError, match="diverg"):
        output_error(model, man, AIRCRAFT, start=start, bias_free=False)


def test_bounds_are_respected():
    man, model, truth = short_period_maneuver(np.random.default_rng(3))
    bounded = model.with_parameters(bounds={"Cmq": (-11.0, -1.0)})
    res = output_error(bounded, man, AIRCRAFT, bias_free=("q", "az"))
    assert -11.0 <= res.estimates["Cmq"] <= -1.0
    assert "Cmq" in res.at_bounds  # the truth (-12) lies outside the bounds


def test_predict_held_out_maneuver():
    rng = np.random.default_rng(8)
    man, model, truth = short_period_maneuver(rng, name="fit")
    res = output_error(model, man, AIRCRAFT, bias_free=("q", "az"))
    other, _, _ = short_period_maneuver(rng, name="held_out", amplitude=np.radians(1.5), step_s=0.5)
    pred = predict(model, res.estimates, other, AIRCRAFT, bias_free=("q", "az"))
    assert np.all(pred.quality.tic < 0.1)
    assert np.all(pred.quality.r_squared > 0.9)
    # a wrong model predicts worse
    wrong = dict(res.estimates, Cma=0.5 * res.estimates["Cma"])
    bad = predict(model, wrong, other, AIRCRAFT, bias_free=("q", "az"))
    assert np.all(bad.quality.tic > pred.quality.tic)
