"""Segmentation of whole simulated sorties against the simulation's exact maneuver truth.

``ftdb.sim.fly_sortie`` flies trims, maneuvers and recoveries in one continuous record with the
demo sensor errors (biases, scale factors, white noise; seeded), once in calm air and once in
Dryden turbulence. Every maneuver of the truth must be found with start and end within 1 s
and the right type, with at most 5 % false maneuvers (calm air; the turbulent sortie is held
to 80 %, see docs/segmentation.md for the measured figures).
"""

from __future__ import annotations

import numpy as np
import pytest

from ftdb.sim import Leg, SortiePlan, demo_sensors, fly_sortie
from ingest.segmentation.events import EventConfig, find_events
from ingest.segmentation.segment import segment

ALL = ("short_period_3211", "short_period_doublet", "phugoid", "aileron_doublet",
       "bank_to_bank", "dutch_roll", "multisine", "roller_coaster", "windup_turn", "slowdown",
       "level_accel_decel")  # fmt: skip
TOL = 1.0  # s on start and end


def score(res, seg) -> dict[str, float]:
    """Found / extent / class fractions of the truth maneuvers and the false fraction."""
    det = list(seg.maneuvers)
    used: set[int] = set()
    found = ext = cls = 0
    for m in res.maneuvers:
        js = [j for j, d in enumerate(det)
              if j not in used and d.t_start < m.t_end and d.t_end > m.t_start]  # fmt: skip
        if not js:
            continue
        used.add(js[0])
        d = det[js[0]]
        found += 1
        ok = abs(d.t_start - m.t_start) <= TOL and abs(d.t_end - m.t_end) <= TOL
        ext += ok
        cls += ok and d.type == m.maneuver_type
    n = len(res.maneuvers)
    return {"found": found / n, "extent": ext / n, "class": cls / max(ext, 1),
            "false": (len(det) - len(used)) / max(len(det), 1)}  # fmt: skip


def _measured(res):
    t, ch = res.measured["fast"]
    return t, dict(ch)


@pytest.fixture(scope="module")
def calm():
    plan = SortiePlan("SEG-CALM", (Leg(1500.0, 60.0, "clean", ALL),), wind=(3.0, -2.0, 0.0))
    return fly_sortie("ftdb-light", plan, seed=11, sensors=demo_sensors("ftdb-light"))


@pytest.fixture(scope="module")
def turbulent():
    kinds = ("short_period_3211", "aileron_doublet", "dutch_roll", "roller_coaster", "slowdown")
    plan = SortiePlan("SEG-TURB", (Leg(6000.0, 190.0, "clean", kinds),), wind=(-5.0, 4.0, 0.0))
    return fly_sortie("ftdb-jet", plan, seed=12, turbulence=1.0,
                      sensors=demo_sensors("ftdb-jet"))  # fmt: skip


def test_calm_sortie_all_maneuvers_found_timed_and_classified(calm) -> None:
    t, ch = _measured(calm)
    seg = segment(t, ch)
    s = score(calm, seg)
    assert s["found"] >= 0.95 and s["extent"] >= 0.95, s
    assert s["class"] >= 0.95 and s["false"] <= 0.05, s
    by_type = {d.type: d for d in seg.maneuvers}
    assert by_type["short_period"].input_type in ("3211", "doublet")
    assert by_type["dutch_roll"].axis == "yaw" and by_type["multisine"].axis == "multi"
    # calm air, trimmed before every input: no turbulence or trim flags on any maneuver
    assert not any({"turbulence", "trim_not_steady", "dropouts"} & set(d.quality_flags)
                   for d in seg.maneuvers)  # fmt: skip


def test_calm_sortie_with_perfect_controls(calm) -> None:
    """The calm sortie with noise-free surfaces and flaps and an exactly constant throttle
    during every maneuver (the simulation's own control positions, biases and scale factors
    kept): every maneuver found, timed and typed as with noisy controls. A noise estimate of 0
    must not make round-off count as control motion (floors in segmentation.floors)."""
    t, ch = _measured(calm)
    sensors = demo_sensors("ftdb-light")
    for c in ("de", "da", "dr", "df", "throttle"):
        e = sensors.error(c)
        ch[c] = e.scale * np.asarray(calm.true[c], dtype=np.float64)[: len(t)] + e.bias
    held = [ch["throttle"][(t >= m.t_start) & (t <= m.t_end)] for m in calm.maneuvers]
    assert sum(np.ptp(x) == 0.0 for x in held) >= 9  # exactly constant (not the throttle inputs)
    seg = segment(t, ch)
    s = score(calm, seg)
    assert s["found"] >= 0.95 and s["extent"] >= 0.95, s
    assert s["class"] >= 0.95 and s["false"] <= 0.05, s
    assert not any(why in ("throttle not held", "nothing held") for _a, _b, why in seg.rejected)
    # without a throttle channel (some control must be held): as good as the noisy controls
    noisy = {c: v for c, v in _measured(calm)[1].items() if c != "throttle"}
    perfect = {c: v for c, v in ch.items() if c != "throttle"}
    s_noisy, s_perfect = score(calm, segment(t, noisy)), score(calm, segment(t, perfect))
    assert s_perfect["found"] >= s_noisy["found"] and s_perfect["false"] <= 0.05, s_perfect
    assert s_perfect["extent"] >= s_noisy["extent"], (s_perfect, s_noisy)


def test_calm_sortie_flight_condition_from_the_trim(calm) -> None:
    t, ch = _measured(calm)
    seg = segment(t, ch)
    for m in calm.maneuvers:
        d = next(d for d in seg.maneuvers if d.t_start < m.t_end and d.t_end > m.t_start)
        fc = m.flight_condition
        # demo sensor errors: h bias 6 m, TAS 1 % + 0.4 m/s; Mach noise only
        assert d.condition["altitude"] == pytest.approx(fc["altitude"], abs=15.0)
        assert d.condition["vtas"] == pytest.approx(fc["vtas"], rel=0.02, abs=0.6)
        assert d.condition["mach"] == pytest.approx(fc["mach"], abs=0.003)
        assert d.condition["load_factor"] == pytest.approx(fc["nz"], abs=0.03)


def test_turbulent_sortie(turbulent) -> None:
    t, ch = _measured(turbulent)
    seg = segment(t, ch)
    s = score(turbulent, seg)
    assert s["found"] >= 0.8 and s["extent"] >= 0.8, s
    assert s["class"] >= 0.8 and s["false"] <= 0.2, s
    assert sum("turbulence" in d.quality_flags for d in seg.maneuvers) >= len(seg.maneuvers) - 1


def test_declared_maneuvers_take_precedence(calm) -> None:
    t, ch = _measured(calm)
    m = calm.maneuvers[0]
    seg = segment(t, ch, declared=[(m.t_start - 0.5, m.t_end + 0.5)])
    assert not any(d.t_start < m.t_end and d.t_end > m.t_start for d in seg.maneuvers)
    assert len(seg.maneuvers) == len(calm.maneuvers) - 1


def test_no_maneuver_in_a_steady_record(calm) -> None:
    t, ch = _measured(calm)
    first = calm.maneuvers[0].t_start - 0.5  # the trim before the first maneuver
    sel = t < first
    seg = segment(t[sel], {k: np.asarray(v)[sel] for k, v in ch.items()})
    assert seg.maneuvers == ()


def test_record_ending_during_an_input(calm) -> None:
    """A record cut while the elevator is moving (the input's edge runs to the last sample):
    segmentation finishes and the maneuvers before the cut are still found."""
    t, ch = _measured(calm)
    k = next(i for i, m in enumerate(calm.maneuvers) if i > 0 and m.axis == "pitch")
    m = calm.maneuvers[k]
    _evs, tracks = find_events(t, ch)
    edge = next(e for e in tracks["de"].edges if e.i_on > np.searchsorted(t, m.t_start))
    sel = slice(0, edge.i_peak + 2)
    seg = segment(t[sel], {c: np.asarray(v)[sel] for c, v in ch.items()})
    before = [x for x in calm.maneuvers if x.t_end < m.t_start]
    for x in before:
        d = [d for d in seg.maneuvers if d.t_start < x.t_end and d.t_end > x.t_start]
        assert d and abs(d[0].t_start - x.t_start) <= TOL and abs(d[0].t_end - x.t_end) <= TOL
        assert d[0].type == x.maneuver_type
    assert all(d.t_end <= t[sel][-1] for d in seg.maneuvers)


def test_controls_that_never_stop_give_no_maneuver_and_bounded_clusters() -> None:
    """Controls in continuous sine motion (no trim, nothing held): no maneuver, and no rejected
    input cluster is longer than the maximum maneuver duration (180 s) plus its last edge (a
    few s at these rates; it used to chain the whole record)."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 900.0, 0.01)
    deg = np.pi / 180.0
    ch = {
        "de": 1.5 * deg * np.sin(2 * np.pi * 0.4 * t) + 0.01 * deg * rng.standard_normal(t.size),
        "da": 2.0 * deg * np.sin(2 * np.pi * 0.25 * t) + 0.01 * deg * rng.standard_normal(t.size),
        "dr": 1.0 * deg * np.sin(2 * np.pi * 0.15 * t) + 0.01 * deg * rng.standard_normal(t.size),
        "q": 0.02 * np.sin(2 * np.pi * 0.4 * t - 0.5),
        "phi": 0.05 * np.sin(2 * np.pi * 0.25 * t),
    }
    seg = segment(t, ch)
    assert seg.maneuvers == ()
    assert len(seg.rejected) > 100
    assert max(b - a for a, b, _why in seg.rejected) <= EventConfig().max_duration + 5.0
