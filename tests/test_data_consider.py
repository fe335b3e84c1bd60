"""Consider covariance of data corrections (``analysis.estimation.data_consider``): a sensor
calibration known to sigma (an alpha-vane scale factor, a pitch-gyro bias) carried into the
output-error estimate, SE^2 = SE_noise^2 + (shift)^2, the shift for +1 sigma checked against
re-fits of the data moved by -/+ sigma (central difference)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from analysis.estimation import output_error
from analysis.estimation.data_consider import DataTerm
from analysis.estimation.synthetic import AIRCRAFT, short_period_maneuver

SIGMA = {"alpha_scale": 0.01, "q_bias": 0.002}  # 1 % of the vane scale; 0.11 deg/s


def _moved(man, name: str, by: float):
    """The maneuver with the correction ``name`` moved by ``by`` (true = measured / scale,
    true = measured - bias)."""
    sig = dict(man.signals)
    if name == "alpha_scale":
        sig["alpha"] = sig["alpha"] / (1.0 + by)
    else:
        sig["q"] = sig["q"] - by
    return dataclasses.replace(man, signals=sig)


@pytest.fixture(scope="module")
def fits():
    man, model, _ = short_period_maneuver(np.random.default_rng(7), duration=20.0)
    kw = {"bias_free": ("q", "az")}
    terms = [DataTerm(n, s, lambda m, n=n, s=s: _moved(m, n, s)) for n, s in SIGMA.items()]
    out = {"base": output_error(model, man, AIRCRAFT, **kw),
           "cons": output_error(model, man, AIRCRAFT, data_terms=terms, **kw)}  # fmt: skip
    for n, s in SIGMA.items():
        for sign in (-1, 1):
            out[n, sign] = output_error(model, _moved(man, n, sign * s), AIRCRAFT, **kw)
    return out


def test_the_shift_is_that_of_refits_and_adds_to_the_variance(fits):
    base, cons = fits["base"], fits["cons"]
    terms = cons.extra["data_consider"]
    assert set(terms) == set(SIGMA)
    total = dict.fromkeys(("CLa", "Cma", "Cmq", "Cmde"), 0.0)
    for n in SIGMA:
        for k in total:
            fd = (fits[n, 1].estimates[k] - fits[n, -1].estimates[k]) / 2.0
            assert terms[n]["shift"][k] == pytest.approx(fd, rel=0.05, abs=1e-6), (n, k)
            total[k] += fd**2
    moved = 0
    for k, add in total.items():
        assert cons.estimates[k] == pytest.approx(base.estimates[k], rel=1e-12), k
        assert cons.std_errors[k] ** 2 - base.std_errors[k] ** 2 == pytest.approx(add, rel=0.1)
        moved += add > base.std_errors[k] ** 2  # the calibration matters beside the noise
    # alpha read 1 % small: the lift and moment slopes come out larger
    assert moved >= 2
    assert terms["alpha_scale"]["shift"]["CLa"] > 0 and terms["alpha_scale"]["shift"]["Cma"] < 0


def test_a_term_that_touches_nothing_adds_nothing(fits):
    man, model, _ = short_period_maneuver(np.random.default_rng(7), duration=20.0)
    res = output_error(model, man, AIRCRAFT, bias_free=("q", "az"),
                       data_terms=[DataTerm("beta_bias", 0.01, lambda m: m)])  # fmt: skip
    assert res.std_errors == pytest.approx(fits["base"].std_errors, rel=1e-12)
    assert res.extra["data_consider"]["beta_bias"]["shift"]["Cma"] == 0.0


def test_filter_error_carries_the_data_term():
    """Filter error: the same rule, the shift checked against re-fits at -/+ sigma (15 %: the
    shift holds the innovation covariance R, the re-fits estimate it again)."""
    from analysis.estimation.filter_error import filter_error

    man, model, _ = short_period_maneuver(np.random.default_rng(7), duration=12.0)
    s = SIGMA["alpha_scale"]
    kw = {"bias_free": ("q", "az")}
    term = DataTerm("alpha_scale", s, lambda m: _moved(m, "alpha_scale", s))
    r = filter_error(model, man, AIRCRAFT, data_terms=[term], **kw)
    lo, hi = (filter_error(model, _moved(man, "alpha_scale", sign * s), AIRCRAFT, **kw)
              for sign in (-1, 1))  # fmt: skip
    shift = r.extra["data_consider"]["alpha_scale"]["shift"]
    for k in ("CLa", "Cma"):
        fd = (hi.estimates[k] - lo.estimates[k]) / 2.0
        assert shift[k] == pytest.approx(fd, rel=0.15), k
        added = r.std_errors[k] ** 2 - r.extra["std_errors_noise_only"][k] ** 2
        assert added == pytest.approx(shift[k] ** 2, rel=1e-6), k
