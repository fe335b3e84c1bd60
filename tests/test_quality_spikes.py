"""The ``spikes`` check against a local robust model: no false alarms on simulated flights
(noise-free and with the demo sensor errors), purpose-made spikes all found with their
times, and the shapes that are not spikes (steps, rate-limited corners, heavy-tailed noise).

Truth: a light-aircraft sortie flown by ``ftdb.sim.fly_sortie`` (seeded) with a 3211, an
aileron doublet, a bank-to-bank and a slowdown: rate-limited control corners, steps and
throttle chops. The same flight is measured twice from its true states: ideal sensors and
the demo sensor errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftdb.sim import Leg, SortiePlan, demo_sensors, fly_sortie
from ftdb.sim.sensors import SensorModel
from ftdb.vocab import CHANNELS_BY_NAME
from ingest.quality import BlockChecks, ChannelChecks, check_channel
from ingest.quality.spikes import SPIKE_FLOOR

KINDS = ("short_period_3211", "aileron_doublet", "bank_to_bank", "slowdown")


@pytest.fixture(scope="module")
def flights() -> dict[str, dict]:
    plan = SortiePlan("SPIKES", (Leg(1500.0, 60.0, "clean", KINDS),), wind=(3.0, -2.0, 0.0))
    res = fly_sortie("ftdb-light", plan, seed=17, sensors=SensorModel.ideal())
    noisy = demo_sensors("ftdb-light").measure(res.t, res.true, 50.0, np.random.default_rng(4))
    return {"clean": res.measured, "noisy": noisy}


def _unit(c: str) -> str:
    return CHANNELS_BY_NAME[c].unit if c in CHANNELS_BY_NAME else ""


def _check(c: str, x: np.ndarray, t: np.ndarray) -> dict:
    acc = ChannelChecks(c, canonical=c, unit=_unit(c))
    t_ns = np.rint(t * 1e9).astype(np.int64)
    for i in range(0, x.size, 4096):  # chunked as at ingest
        acc.update(x[i : i + 4096], t_ns[i : i + 4096])
    return {r.name: r for r in acc.results(float(np.median(np.diff(t))))}


@pytest.mark.parametrize("kind", ["clean", "noisy"])
def test_simulated_flight_has_no_fail_and_no_spike(flights, kind: str) -> None:
    for group, (t, ch) in flights[kind].items():
        for c, x in ch.items():
            res = _check(c, np.asarray(x, dtype=np.float64), t)
            assert res["spikes"].figures["n_spikes"] == 0, (kind, group, c, res["spikes"].message)
            bad = {n: r.message for n, r in res.items() if r.verdict == "fail"}
            assert not bad, (kind, group, c, bad)


def _smooth_rows(x: np.ndarray, c: str) -> np.ndarray:
    """Rows (every 50th) whose 13 neighbours have second differences under 10 resolution
    floors in the noise-free signal: in motion or at rest, but not at an input corner."""
    dd = np.abs(np.diff(x, 2))
    rows = np.arange(100, x.size - 100, 50)
    near = np.array([dd[r - 7 : r + 6].max() for r in rows])
    return rows[near < 10.0 * SPIKE_FLOOR[_unit(c)]]


@pytest.mark.parametrize("kind", ["clean", "noisy"])
def test_purpose_made_spikes_are_all_found_with_their_times(flights, kind: str) -> None:
    """Single-sample spikes of 30 noise sigmas (noise-free: 30 resolution floors) at known
    rows of channels in motion (during maneuvers) and at rest, away from input corners."""
    t, ch = flights[kind]["fast"]
    _t, true = flights["clean"]["fast"]  # where the signal is smooth (not at an input corner)
    rng = np.random.default_rng(8)
    sigma = {c: e.noise for c, e in demo_sensors("ftdb-light").errors.items()}
    for c in ("q", "p", "de", "da", "vtas", "h", "az", "psi"):
        x = np.asarray(ch[c], dtype=np.float64).copy()
        size = 30.0 * (sigma[c] if kind == "noisy" else SPIKE_FLOOR[_unit(c)])
        rows = np.sort(rng.choice(_smooth_rows(np.asarray(true[c]), c), 6, replace=False))
        x[rows] += size * rng.choice([-1.0, 1.0], rows.size)
        if c == "psi":
            x = np.remainder(x, 2 * math.pi)  # a heading kept in [0, 2 pi)
        sp = _check(c, x, t)["spikes"]
        assert sp.figures["n_spikes"] == rows.size, (kind, c, sp.message, rows)
        assert sp.figures["rows"] == rows.tolist(), c
        np.testing.assert_allclose(sp.figures["times_s"], t[rows], atol=1e-9)
        assert sp.verdict == "warn" and f"at {t[rows[0]]:.6g}" in sp.message, sp.message


def test_steps_corners_and_heavy_tailed_noise_are_not_spikes() -> None:
    """Noise-free: a step, a triangle (rate-limited doublet reversal) and a clipped sine;
    with noise: Student-t noise (3 degrees of freedom, heavy tails, like timing jitter)."""
    t = np.arange(20_000) * 0.01
    deg = math.pi / 180.0
    step = np.where(t > 50.0, 2.0 * deg, 0.0)
    tri = np.clip(3.0 * deg - np.abs(t - 100.0) * 60.0 * deg, 0.0, None)  # 60 deg/s ramps
    clipped = np.clip(5.0 * deg * np.sin(2 * math.pi * 0.3 * t), -3.0 * deg, 3.0 * deg)
    for x in (step, tri, clipped, step + tri + clipped):
        sp = {r.name: r for r in check_channel("de", x, dt_s=0.01, canonical="de", unit="rad")}
        assert sp["spikes"].figures["n_spikes"] == 0, sp["spikes"].message
    ramp = tri.copy()
    ramp[[9_980, 10_020]] += 0.2 * deg  # on the 60 deg/s ramps (0.6 deg per sample)
    sp = {r.name: r for r in check_channel("de", ramp, dt_s=0.01, canonical="de", unit="rad")}
    assert sp["spikes"].figures["rows"] == [9_980, 10_020], sp["spikes"].message
    rng = np.random.default_rng(5)
    heavy = 0.05 * np.sin(0.7 * t) + 0.002 * rng.standard_t(3, t.size)
    res = {r.name: r for r in check_channel("q", heavy, dt_s=0.01, canonical="q", unit="rad/s")}
    assert res["spikes"].verdict != "fail", res["spikes"].message
    assert res["spikes"].figures["fraction"] < 1e-3
    heavy[[3000, 9000]] += 0.2  # 100 sigmas: still found in heavy-tailed noise
    res = {r.name: r for r in check_channel("q", heavy, dt_s=0.01, canonical="q", unit="rad/s")}
    assert {3000, 9000} <= set(res["spikes"].figures["rows"])


def test_few_samples_warn_instead_of_failing() -> None:
    x = np.zeros(50)
    x[20] = 1.0
    sp = {r.name: r for r in check_channel("raw", x, dt_s=1.0)}["spikes"]
    assert sp.figures["n_spikes"] == 1 and sp.verdict == "warn" and "only 50" in sp.message


def test_block_checks_give_the_same_spikes_and_times(flights) -> None:
    t, ch = flights["noisy"]["fast"]
    t_ns = np.rint(t * 1e9).astype(np.int64)
    names = ["q", "de", "psi"]
    cols = {c: np.asarray(ch[c], dtype=np.float64).copy() for c in names}
    cols["q"][[500, 4095, 4096, 9000]] += 0.05
    ref = {c: ChannelChecks(c, canonical=c, unit=_unit(c)) for c in names}
    blk = BlockChecks([ChannelChecks(c, canonical=c, unit=_unit(c)) for c in names])
    for i in range(0, t.size, 4096):
        sl = slice(i, i + 4096)
        for c in names:
            ref[c].update(cols[c][sl], t_ns[sl])
        blk.update([cols[c][sl] for c in names], t_ns[sl])
    for acc in blk.channels:
        a = {r.name: r for r in ref[acc.name].results(0.02)}["spikes"]
        b = {r.name: r for r in acc.results(0.02)}["spikes"]
        assert a.figures == b.figures and a.message == b.message
    q = {r.name: r for r in blk.channels[0].results(0.02)}["spikes"]
    assert q.figures["rows"] == [500, 4095, 4096, 9000]
    np.testing.assert_allclose(q.figures["times_s"], t[[500, 4095, 4096, 9000]], atol=1e-9)
