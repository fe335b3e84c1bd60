"""Consider covariance (``analysis.estimation.consider``): a fixed term's uncertainty carried
into the free parameters' standard errors, SE^2 = SE_noise^2 + (S sigma)^2, with S = d
theta / d c checked against re-fits at c -/+ h (central difference)."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.estimation import EstimationError, output_error
from analysis.estimation.synthetic import AIRCRAFT, short_period_maneuver

H = 0.5  # Cmadot step of the finite-difference check [1/rad]


@pytest.fixture(scope="module")
def fits():
    """The synthetic 3211 short period (truth Cmadot 0), fitted with Cmadot fixed at
    -h, 0, +h (no consider) and at 0 with sigma 1 and 3."""
    man, model, _ = short_period_maneuver(np.random.default_rng(7), duration=20.0)
    out = {}
    for c in (-H, 0.0, H):
        m = model.with_parameters(fixed={"Cmadot": c})
        out[c] = output_error(m, man, AIRCRAFT, bias_free=("q", "az"))
    m0 = model.with_parameters(fixed={"Cmadot": 0.0})
    for s in (1.0, 3.0):
        out[f"s{s:g}"] = output_error(m0, man, AIRCRAFT, bias_free=("q", "az"),
                                      consider={"Cmadot": s})  # fmt: skip
    return out


def test_consider_grows_the_standard_errors_by_s_sigma(fits):
    """The estimates do not move; SE^2 - SE_noise^2 = (S sigma)^2 with S from re-fits (2 %);
    the noise-only SE is the plain fit's; a larger sigma gives a larger SE."""
    base, lo, hi = fits[0.0], fits[-H], fits[H]
    for key in ("s1", "s3"):
        r, sigma = fits[key], float(key[1:])
        extra = r.extra["consider"]["Cmadot"]
        assert extra["sigma"] == sigma
        for k in ("CLa", "Cma", "Cmq", "Cmde"):
            assert r.estimates[k] == pytest.approx(base.estimates[k], rel=1e-9), k
            assert r.extra["std_errors_noise_only"][k] == pytest.approx(base.std_errors[k], 1e-9)
            s_fd = (hi.estimates[k] - lo.estimates[k]) / (2 * H)
            assert extra["sensitivity"][k] == pytest.approx(s_fd, rel=0.02, abs=1e-4), k
            added = r.std_errors[k] ** 2 - base.std_errors[k] ** 2
            assert added == pytest.approx((s_fd * sigma) ** 2, rel=0.04, abs=1e-10), k
    # Cmq carries Cmadot almost one to one (the short period sees Cmq + Cmadot)
    assert fits["s1"].extra["consider"]["Cmadot"]["sensitivity"]["Cmq"] == pytest.approx(
        -1.0, abs=0.15
    )
    assert base.std_errors["Cmq"] < fits["s1"].std_errors["Cmq"] < fits["s3"].std_errors["Cmq"]
    # corrected (coloured-residual) bounds carry the same term
    for k in ("Cma", "Cmq"):
        assert fits["s3"].std_errors_corrected[k] > base.std_errors_corrected[k]


def test_consider_refuses_a_free_term():
    man, model, _ = short_period_maneuver(np.random.default_rng(1), duration=8.0)
    with pytest.raises(EstimationError, match="consider term 'Cmq' is free"):
        output_error(model, man, AIRCRAFT, consider={"Cmq": 1.0})


def test_filter_error_carries_the_consider_term():
    """Filter error: the same rule, S checked against re-fits at Cmadot -/+ h (2 %)."""
    from analysis.estimation.filter_error import filter_error

    man, model, _ = short_period_maneuver(np.random.default_rng(7), duration=12.0)
    fit = {c: filter_error(model.with_parameters(fixed={"Cmadot": c}), man, AIRCRAFT,
                           bias_free=("q", "az"), consider={"Cmadot": 1.0} if c == 0 else None)
           for c in (-H, 0.0, H)}  # fmt: skip
    r = fit[0.0]
    sens = r.extra["consider"]["Cmadot"]["sensitivity"]
    for k in ("Cma", "Cmq"):
        s_fd = (fit[H].estimates[k] - fit[-H].estimates[k]) / (2 * H)
        assert sens[k] == pytest.approx(s_fd, rel=0.02), k
        added = r.std_errors[k] ** 2 - r.extra["std_errors_noise_only"][k] ** 2
        assert added == pytest.approx(s_fd**2, rel=0.04), k
