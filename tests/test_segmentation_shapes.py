"""Input-shape recognition on the designed signals of ftdb.sim.inputs (docs/domain.md §9),
passed through a first-order actuator (tau 0.05 s) with white measurement noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftdb.sim import inputs
from ingest.segmentation.shapes import recognise
from ingest.segmentation.signals import FilledChannels, fill_gaps, moving_average

DT = 0.02
T = np.arange(0.0, 30.0, DT)
DEG = math.pi / 180.0


def _measured(u: np.ndarray, seed: int) -> np.ndarray:
    a = 1.0 - math.exp(-DT / 0.05)
    y = np.zeros_like(u)
    for i in range(1, len(u)):
        y[i] = y[i - 1] + a * (u[i] - y[i - 1])
    return y + np.random.default_rng(seed).normal(0.0, 0.02 * DEG, len(u))


CASES = {
    "step": lambda t: inputs.step(t, t0=1.0, amplitude=2 * DEG),
    "pulse": lambda t: inputs.pulse(t, t0=1.0, width=2.0, amplitude=2 * DEG),
    "doublet": lambda t: inputs.doublet(t, t0=1.0, dt=0.5, amplitude=2 * DEG),
    "3211": lambda t: inputs.multistep(t, t0=1.0, dt=0.35, amplitude=2 * DEG),
    "multistep": lambda t: inputs.multistep(
        t, t0=1.0, dt=0.4, amplitude=2 * DEG, pattern=(1, 1, 1, 1, 1, 1)
    ),  # fmt: skip
    "bank_to_bank": lambda t: inputs.bank_to_bank(
        t, t0=1.0, amplitude=3 * DEG, roll_time=2.0, hold_time=3.0
    ),  # fmt: skip
    "sweep": lambda t: inputs.sweep(
        t, t0=1.0, duration=20.0, f0=0.1, f1=1.5, amplitude=2 * DEG
    ),  # fmt: skip
    "ramp": lambda t: inputs.ramp(t, t0=1.0, duration=15.0, amplitude=5 * DEG),
}


@pytest.mark.parametrize("kind", sorted(CASES))
def test_designed_inputs_are_recognised(kind: str) -> None:
    u = CASES[kind](T)
    end = int(np.flatnonzero(np.abs(u) > 1e-9)[-1]) + 25
    sel = slice(int(0.9 / DT), min(end, len(T)) if kind != "step" else int(8.0 / DT))
    y = _measured(u, seed=len(kind))
    assert recognise(y[sel], DT).input_type == kind


def test_multisine_is_not_a_multistep() -> None:
    u = inputs.multisine(T, t0=1.0, period=20.0, harmonics=[1, 4, 7, 10, 13],
                         amplitude=2 * DEG)  # fmt: skip
    y = _measured(u, seed=3)
    assert recognise(y[int(0.9 / DT) : int(21.5 / DT)], DT).input_type == "multisine"


def test_moving_average_is_the_mean_over_the_shrinking_centred_window() -> None:
    """Against a direct mean per sample over [i - n//2, i - n//2 + n) clipped to the record."""
    rng = np.random.default_rng(5)
    for m in (0, 1, 2, 5, 17, 40):
        x = rng.standard_normal(m) * 10.0
        for n in (1, 2, 3, 4, 7, 10, 25, 60):
            want = np.array(
                [x[max(0, i - n // 2) : min(m, i - n // 2 + n)].mean() for i in range(m)]
            )
            assert np.allclose(moving_average(x, n), want, rtol=0, atol=1e-12), (m, n)


def test_filled_channels_fill_each_channel_once_like_fill_gaps() -> None:
    x = np.array([np.nan, 1.0, np.nan, np.nan, 4.0, np.nan])
    filled = FilledChannels({"a": x, "b": np.full(4, np.nan)})
    y, all_bad = filled.get("a")
    assert np.array_equal(y, fill_gaps(x)[0]) and not all_bad
    assert np.allclose(y, [1.0, 1.0, 2.0, 3.0, 4.0, 4.0])
    assert filled.get("a")[0] is y  # computed once
    assert filled.get("b")[1] and filled.get("c") is None
