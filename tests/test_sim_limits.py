"""The demo aircraft definitions carry the simulation's actuator position limits (``[limits]``),
and segmentation's saturation flag uses them: a rudder doublet commanded past the rudder stop
is flagged, the same maneuver without the limits, or within them, is not."""

from __future__ import annotations

import tomllib

import pytest

from ftdb.sim import AIRCRAFT, Leg, ManeuverSpec, SortiePlan, demo_sensors, fly_sortie
from ftdb.sim.definition import aircraft_toml
from ingest.segmentation.segment import segment


@pytest.mark.parametrize("name", sorted(AIRCRAFT))
def test_definition_limits_are_the_actuator_limits(name: str) -> None:
    ac = AIRCRAFT[name]
    limits = tomllib.loads(aircraft_toml(ac))["limits"]
    assert set(limits) == {"de", "da", "dr", "throttle"}
    for control, act in ac.actuators.items():
        assert limits[control] == [act.lower, act.upper]
        assert act.lower < 0.0 < act.upper or control == "throttle"


def _dutch_roll(scale: float):
    plan = SortiePlan(
        "LIM", (Leg(1500.0, 60.0, "clean", (ManeuverSpec("dutch_roll", (("scale", scale),)),)),)
    )
    res = fly_sortie("ftdb-light", plan, seed=3, sensors=demo_sensors("ftdb-light"))
    t, ch = res.measured["fast"]
    return res, t, dict(ch)


def _at_truth(res, maneuvers):
    """The detected maneuver overlapping the simulated one."""
    (m,) = res.maneuvers
    (d,) = [d for d in maneuvers if d.t_start < m.t_end and d.t_end > m.t_start]
    return d


def test_saturation_flag_from_the_definition_limits() -> None:
    ac = AIRCRAFT["ftdb-light"]
    limits = {k: tuple(v) for k, v in tomllib.loads(aircraft_toml(ac))["limits"].items()}
    # 2.5 deg x 11 = 27.5 deg commanded; the rudder stops at 24 deg
    res, t, ch = _dutch_roll(11.0)
    assert max(abs(res.true["dr"])) == pytest.approx(ac.actuators["dr"].upper, rel=1e-9)
    assert "saturation" in _at_truth(res, segment(t, ch, limits=limits).maneuvers).quality_flags
    assert "saturation" not in _at_truth(res, segment(t, ch).maneuvers).quality_flags
    # the designed 2.5 deg doublet stays far from the stops
    res, t, ch = _dutch_roll(1.0)
    m = _at_truth(res, segment(t, ch, limits=limits).maneuvers)
    assert m.type == "dutch_roll" and "saturation" not in m.quality_flags
