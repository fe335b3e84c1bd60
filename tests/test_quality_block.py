"""BlockChecks (all channels of a chunk at once) against ChannelChecks.update, channel by channel.

Simulated channels with injected faults at known rows (NaN runs, Inf, frozen runs and spikes
across chunk borders, saturation at both extremes, out-of-range values in the wrong unit,
wrapped heading, discrete and sparse channels) go through both, in chunks of several sizes;
every figure, verdict and message of ``results()`` and every ``stats()`` value must be equal.
A few known-truth figures are checked on the block results as well.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ingest.quality import ChannelChecks, Thresholds
from ingest.quality.block import BlockChecks

DT = 0.01
N = 14_000
BORDER = 4096  # spikes and frozen runs are placed around multiples of this chunk size


def _noise(rng: np.random.Generator, n: int, amp: float, sigma: float) -> np.ndarray:
    t = np.arange(n) * DT
    return amp * np.sin(0.7 * t) + sigma * rng.standard_normal(n)


def _channels(n: int, seed: int, b: int = BORDER) -> list[tuple[dict, np.ndarray]]:
    """(ChannelChecks keyword arguments, samples) with faults at known rows (``b``: border)."""
    rng = np.random.default_rng(seed)
    out: list[tuple[dict, np.ndarray]] = []
    # pitch rate, quantised (zero steps), with NaN runs, one Inf, spikes and a frozen run that
    # cross chunk borders
    q = np.round(_noise(rng, n, 0.05, 0.002), 4)
    q[b - 1] += 0.5  # last sample of a chunk
    q[2 * b] -= 0.6  # first sample of a chunk
    q[b // 5] += 0.4
    q[b + 100 : b + 140] = np.nan
    q[n // 2 + 3] = np.inf
    q[3 * b - 150 : 3 * b + 100] = q[3 * b - 150]  # 2.5 s frozen across a border
    out.append(({"name": "q", "canonical": "q", "unit": "rad/s"}, q))
    # elevator clipped at both ends (saturation), flat at the extremes also across borders
    de = np.clip(_noise(rng, n, 0.6, 0.01), -0.45, 0.4)
    out.append(({"name": "de", "canonical": "de", "unit": "rad"}, de))
    # roll rate in deg/s declared as rad/s: out of range, unit mix-up
    p = np.degrees(_noise(rng, n, 0.5, 0.01)) * 3
    out.append(({"name": "p", "canonical": "p", "unit": "rad/s"}, p))
    # heading about north, wrapping, with one real outlier
    psi = np.remainder(0.003 * np.cumsum(rng.standard_normal(n)) * 0.1, 2 * math.pi)
    psi[b] = math.pi
    out.append(({"name": "psi", "canonical": "psi", "unit": "rad"}, psi))
    # discrete channel: gear, constant with one change
    gear = np.ones(n)
    gear[n // 3 :] = 0.0
    out.append(({"name": "gear", "canonical": "gear", "unit": ""}, gear))
    # 10-Hz channel in a 100-Hz group (stride 10, phase 4), with lost samples and a spike
    tt = np.full(n, np.nan)
    tt[4::10] = 288.0 + np.round(0.05 * np.sin(np.arange(tt[4::10].size) * 0.01), 3)
    tt[4 + 10 * 50] += 20.0
    tt[n // 4 : n // 4 + 200] = np.nan
    out.append(({"name": "tt", "canonical": "tt", "unit": "K"}, tt))
    # channel without a canonical name, with -Inf and a value range of its own
    raw = _noise(rng, n, 3.0, 0.1)
    raw[10] = -np.inf
    raw[n // 3 : n // 3 + 10] = 50.0
    out.append(({"name": "raw", "value_range": (-10.0, 10.0)}, raw))
    # constant channel, and a channel with no samples at all
    out.append(({"name": "const", "canonical": "qbar", "unit": "Pa"}, np.full(n, 1500.0)))
    out.append(({"name": "empty"}, np.full(n, np.nan)))
    # a huge-valued channel whose chunk sums overflow (finite values, the long path)
    big = 1e308 * np.sign(_noise(rng, n, 1.0, 0.1))
    out.append(({"name": "big"}, big))
    return out


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b


def _run(
    chans: list[tuple[dict, np.ndarray]], sizes: list[int], thresholds: Thresholds | None = None
) -> tuple[list[ChannelChecks], list[ChannelChecks]]:
    ref = [ChannelChecks(**kw, group="g", thresholds=thresholds) for kw, _ in chans]
    blk = [ChannelChecks(**kw, group="g", thresholds=thresholds) for kw, _ in chans]
    block = BlockChecks(blk)
    n = chans[0][1].size
    s = 0
    k = 0
    while s < n:
        e = min(s + sizes[k % len(sizes)], n)
        for acc, (_kw, x) in zip(ref, chans, strict=True):
            acc.update(x[s:e])
        block.update([x[s:e] for _kw, x in chans])
        s, k = e, k + 1
    return ref, blk


def _assert_equal(ref: list[ChannelChecks], blk: list[ChannelChecks]) -> None:
    for a, b in zip(ref, blk, strict=True):
        ra = [r.as_dict() for r in a.results(DT)]
        rb = [r.as_dict() for r in b.results(DT)]
        assert len(ra) == len(rb), a.name
        for x, y in zip(ra, rb, strict=True):
            assert _same(x, y), (a.name, x, y)
        assert _same(a.stats(), b.stats()), (a.name, a.stats(), b.stats())


def _figures(accs: list[ChannelChecks], channel: str, check: str) -> dict:
    acc = next(a for a in accs if a.name == channel)
    return dict(next(r for r in acc.results(DT) if r.name == check).figures)


@pytest.mark.parametrize("chunk", [63, 64, 65, 511, 512, 1000, BORDER, 65_536])
def test_block_equals_per_channel(chunk: int) -> None:
    chans = _channels(N, seed=chunk)
    ref, blk = _run(chans, [chunk])
    _assert_equal(ref, blk)
    # known truth on the block results
    if chunk > 64 and (BORDER % chunk == 0 or chunk >= N):  # (a scale needs 64 steps)
        spikes = _figures(blk, "q", "spikes")
        assert spikes["n_spikes"] == 3 and spikes["first_row"] == BORDER // 5
        assert _figures(blk, "psi", "spikes")["n_spikes"] == 1
    frozen = _figures(blk, "q", "frozen")
    assert frozen["longest_run_samples"] == 250 and frozen["longest_run_s"] > 2.0
    nan = _figures(blk, "q", "nan_inf")
    assert nan["n_nan"] == 40 and nan["n_inf"] == 1
    sat = _figures(blk, "de", "saturation")
    de = chans[1][1]
    borders = (N - 1) // chunk  # flat pairs split by a chunk border are not counted
    for key, ext in (("flat_at_max", 0.4), ("flat_at_min", -0.45)):
        truth = int(np.count_nonzero((de[1:] == ext) & (de[:-1] == ext)))
        assert truth - borders <= sat[key] <= truth, key
    assert _figures(blk, "p", "unit_plausibility")["likely"] == "deg/s declared as rad/s"
    assert _figures(blk, "tt", "nan_inf")["stride"] == 10
    assert _figures(blk, "raw", "range")["n_outside"] == 10


@pytest.mark.parametrize("chunk", [1, 2, 3, 7])
def test_block_equals_per_channel_tiny_chunks(chunk: int) -> None:
    chans = _channels(900, seed=chunk, b=256)
    ref, blk = _run(chans, [chunk])
    _assert_equal(ref, blk)


def test_block_varying_chunk_sizes_and_many_spikes() -> None:
    """Chunks of changing length (scratch buffers grow and shrink) and a low spike threshold."""
    chans = _channels(N, seed=11)
    ref, blk = _run(chans, [100, 3000, 1, 64, 777, 5000, 2], Thresholds(spike_k=2.0))
    _assert_equal(ref, blk)
    assert _figures(blk, "q", "spikes")["n_spikes"] > 10


def test_block_channels_of_other_dtypes() -> None:
    rng = np.random.default_rng(5)
    ints = rng.integers(-3, 4, N).astype(np.int32)
    f32 = rng.standard_normal(N).astype(np.float32)
    chans = [({"name": "i"}, ints), ({"name": "f"}, f32)]
    ref, blk = _run(chans, [1000])
    _assert_equal(ref, blk)


def test_block_needs_one_column_per_channel() -> None:
    block = BlockChecks([ChannelChecks("a"), ChannelChecks("b")])
    with pytest.raises(ValueError, match="2 channels"):
        block.update([np.zeros(10)])


@pytest.mark.parametrize("chunk", [1000, 1001, 999])
def test_block_zigzag_spikes_at_a_chunk_border(chunk: int) -> None:
    """Two neighbouring spikes on both sides of a border, the first ones of the record."""
    x = _noise(np.random.default_rng(2), 3000, 0.05, 0.002)
    x[999] += 0.5
    x[1000] -= 0.5
    ref, blk = _run([({"name": "q", "canonical": "q"}, x)], [chunk])
    _assert_equal(ref, blk)
    spikes = _figures(blk, "q", "spikes")
    assert spikes["n_spikes"] == 2 and spikes["first_row"] == 999
