"""The built-in demo profiles match the demo CSV columns written by ftdb.sim.demo.

Each demo column (source name, unit, canonical name) must be mapped by the profile of its
aircraft, the control signs must take the aircraft's sign convention to the canonical one, and
the sensor positions must be the simulation's.
"""

from __future__ import annotations

import numpy as np
import pytest

from ftdb.sim import demo
from ftdb.sim.fleet import get_aircraft
from ftdb.sim.sensors import SENSOR_POSITIONS
from ftdb.vocab import SIGN_CONVENTIONS, sign_convention
from ingest import units
from ingest.conventions import apply_sign_conventions
from ingest.profiles import load_profile
from ingest.profiles.mapping import plan_mapping
from ingest.record import RateGroup, RecordData, SourceChannel


@pytest.mark.parametrize("aircraft", ["ftdb-light", "ftdb-jet"])
def test_demo_profile_maps_every_demo_column(aircraft: str) -> None:
    prof = load_profile(aircraft)
    assert prof.time.channel == demo.TIME_COLUMN.source
    ac = get_aircraft(aircraft)
    for col in demo.COLUMNS:
        m = prof.channels[col.source]
        assert m.canonical == col.canonical
        # same conversion as the column's declared unit
        a = units.conversion(m.unit, None)
        b = units.conversion(col.unit, None)
        assert (a.scale, a.offset) == pytest.approx((b.scale, b.offset))
        if col.canonical in demo.CONTROL_SURFACE:  # the profile states the file's convention
            surface = demo.CONTROL_SURFACE[col.canonical]
            conv = ac.sign_convention[surface]
            mine = prof.sign_convention.get(surface, next(iter(SIGN_CONVENTIONS[surface])))
            assert sign_convention(surface, mine) == sign_convention(surface, conv), col.source
            assert m.sign == 1.0, col.source
    pos = SENSOR_POSITIONS[aircraft]
    assert prof.position("alpha_vane") == pos["alpha_vane_position"]
    assert prof.position("beta_vane") == pos["beta_vane_position"]
    assert prof.position("accelerometer") == pos["accel_position"]


def test_demo_column_values_round_trip_to_si() -> None:
    """A demo column value (SI * factor + offset, in the file) maps back to the SI value."""
    prof = load_profile("ftdb-jet")
    chans = {c.source: SourceChannel(c.source, np.zeros(2), c.unit) for c in demo.COLUMNS}
    rec = RecordData([RateGroup("main", chans, time=np.arange(2))], {}, None, "csv", "t", "0")
    ac = get_aircraft("ftdb-jet")
    # the aircraft states the same convention as the profile: converted once, not twice
    mapped, _ = apply_sign_conventions(plan_mapping(prof, rec), prof, ac.sign_convention)
    plan = {p.source: p for p in mapped.channels}
    si = 0.123
    for col in demo.COLUMNS:
        sign = 1.0
        if col.canonical in demo.CONTROL_SURFACE:
            sign = demo.SIGN[ac.sign_convention[demo.CONTROL_SURFACE[col.canonical]]]
        raw = sign * si * col.factor + col.offset
        p = plan[col.source]
        assert raw * p.scale + p.offset == pytest.approx(si, rel=1e-9), col.source
