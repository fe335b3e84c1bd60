"""The joint fit's gain over the best single maneuver (issue 15, "SE <= 0.5x the best single").

Truth: kinematically exact 20-s maneuvers (ingest.compatibility.synthetic: pitch, roll and
yaw pulses and a speed change, constant wind (3, -2, 0) m/s) with the ``large`` injected
errors of benchmarks/compat_joint.py and its demo-grade noise. The joint standard error of a
shared parameter is that of the best single maneuver times about sqrt(the best maneuver's
share of the joint information): below 0.5 needs the best maneuver to hold at most about a
quarter of the information, i.e. four or more comparable maneuvers.

Criteria (one noise seed; the ratio is a property of the information, not of the noise):
six comparable maneuvers (one amplitude, headings 0.5 rad apart) share every sensor error
evenly (largest share <= 0.25) and each joint SE is <= 0.5x the best single maneuver's, like
with like (``JointResult.single_fit_std_error``); a set where one maneuver flies three times
the excitation of four weak ones hands it over 40 % of some parameters' information, and
there the ratio is reported above 0.5 (the target is not met, and the shares say why).
"""

from __future__ import annotations

import statistics

import pytest

from benchmarks.compat_joint import NOISE, SETS, _best_single, _ratios
from ingest.compatibility import CompatibilityConfig
from ingest.compatibility.joint import JointManeuver, fit_joint
from ingest.compatibility.sharing import ManeuverKey
from ingest.compatibility.synthetic import kinematic_flight


def _fit(specs: list[tuple[float, float]]):
    """Joint fit of maneuvers (amplitude, speed change [m/s]) and its ratios and shares."""
    items = []
    for i, (amplitude, dv) in enumerate(specs):
        f = kinematic_flight(duration=20.0, errors=SETS["large"], noise=NOISE, seed=40 + i,
                             amplitude=amplitude, speed_change=dv, wind=(3.0, -2.0, 0.0),
                             heading=0.5 * i)  # fmt: skip
        items.append(JointManeuver(f.t, f.measured, ManeuverKey(i + 1, 1, 1)))
    config = CompatibilityConfig()
    res = fit_joint(items, config=config)
    assert res.converged
    ratios = _ratios(res, _best_single(items, config))
    shares = {p.name: max(p.information.values()) for p in res.shared if p.free}
    return ratios, shares


@pytest.fixture(scope="module")
def even():
    return _fit([(0.8, 8.0)] * 6)


@pytest.fixture(scope="module")
def dominated():
    return _fit([(2.4, 24.0)] + [(0.8, 8.0)] * 4)


def test_comparable_maneuvers_share_the_information_evenly(even) -> None:
    ratios, shares = even
    sensor = {"alpha_bias", "alpha_scale", "beta_bias", "beta_scale", "az_bias", "p_bias",
              "q_bias", "r_bias", "vtas_bias", "vtas_scale"}  # fmt: skip
    assert sensor <= set(ratios)
    for name, share in shares.items():
        assert share <= 0.25, (name, share)


def test_joint_se_is_half_the_best_single_where_shared_evenly(even) -> None:
    ratios, shares = even
    for name, ratio in ratios.items():
        assert ratio <= 0.5, (name, ratio, shares[name])
    # about sqrt(1/6) = 0.41 (alpha_bias lower: like with like, it holds theta_bias there)
    assert statistics.median(ratios.values()) == pytest.approx(6**-0.5, abs=0.06)


def test_a_dominant_maneuver_is_reported_above_half(dominated) -> None:
    ratios, shares = dominated
    big = {n for n in ratios if shares[n] >= 0.4}
    assert len(big) >= 3, shares
    for name in big:
        assert ratios[name] > 0.5, (name, ratios[name], shares[name])
