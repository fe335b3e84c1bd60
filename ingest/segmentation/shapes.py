"""Input-shape recognition: step, pulse, doublet, 3211, multistep, bank-to-bank, sweep,
multisine, ramp (vocabulary ``ftdb.vocab.INPUT_TYPES``).

The deviation of the control from its trim value over the input window is quantised to
-1/0/+1 at 35 % of its peak; the runs of non-zero levels (sign, duration) name the
piecewise-constant shapes (docs/domain.md section 9). Inputs that are in motion most of the time
(less than 30 % of the window still) or that a piecewise-constant fit does not describe
(mean error over the still samples above 12 % of the peak) are sweeps (zero-crossing intervals
shrinking or growing steadily: rank correlation with time above 0.8), multisines (many
crossings) or ramps (monotonic).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ingest.segmentation.signals import moving_average, noise_sigma, runs

__all__ = ["Shape", "recognise"]

LEVEL = 0.35  # fraction of the peak deviation that counts as "deflected"
MIN_RUN = 0.12  # s; shorter runs are transitions
PC_ERROR = 0.12  # mean |deviation - piecewise-constant fit| / peak above which it is smooth
MIN_FLAT = 0.3  # share of the window without motion below which an input is smooth


@dataclass(frozen=True)
class Shape:
    """Recognised input: vocabulary key, peak deviation [SI], run signs and durations [s]."""

    input_type: str
    amplitude: float
    signs: tuple[int, ...]
    durations: tuple[float, ...]
    gaps: tuple[float, ...]
    flat_fraction: float
    returns: bool


def _near(x: float, target: float, tol: float) -> bool:
    return abs(x / target - 1.0) <= tol


def recognise(dev: np.ndarray, dt: float, moving: np.ndarray | None = None) -> Shape:
    """Shape of a control deviation from trim ``dev`` [SI] sampled every ``dt`` [s].

    ``moving``: samples where the control moves; by default where the 0.1 s average changes
    by more than 10 % of the peak (or 4 noise sigmas) within 0.08 s. The flat fraction is the
    share of the window without motion.
    """
    dev = np.asarray(dev, dtype=np.float64)
    if len(dev) < 3:
        return Shape("none", 0.0, (), (), (), 1.0, True)
    ds = moving_average(dev, max(1, int(round(0.1 / dt))))
    amp = float(np.max(np.abs(ds)))
    if amp <= 0:
        return Shape("none", 0.0, (), (), (), 1.0, True)
    if moving is None or len(moving) != len(ds):
        k = max(1, int(round(0.04 / dt)))
        jump = np.abs(np.concatenate([ds[k:], np.full(k, ds[-1])])
                      - np.concatenate([np.full(k, ds[0]), ds[:-k]]))  # fmt: skip
        moving = jump > max(0.1 * amp, 4.0 * _noise(dev))
    flat = 1.0 - float(np.mean(moving))
    level = np.where(ds > LEVEL * amp, 1, np.where(ds < -LEVEL * amp, -1, 0))
    rr = []
    for sgn in (1, -1):
        rr += [(a, b, sgn) for a, b in runs(level == sgn) if (b - a) * dt >= MIN_RUN]
    rr.sort()
    signs = tuple(s for _, _, s in rr)
    durs = tuple((b - a) * dt for a, b, _ in rr)
    gaps = tuple((rr[i + 1][0] - rr[i][1]) * dt for i in range(len(rr) - 1))
    tail = ds[-max(1, int(round(0.3 / dt))) :]
    returns = bool(np.max(np.abs(tail)) < 0.5 * amp)
    sh = dict(amplitude=amp, signs=signs, durations=durs, gaps=gaps, flat_fraction=flat,
              returns=returns)  # fmt: skip
    fit = np.zeros_like(ds)
    for a, b, _sgn in rr:
        fit[a:b] = np.median(ds[a:b])
    still = ~np.asarray(moving, dtype=bool)
    pc_error = float(np.mean(np.abs(ds - fit)[still])) / amp if still.any() else 1.0
    if flat < MIN_FLAT or pc_error > PC_ERROR:
        return Shape(_smooth_kind(ds, dt, amp), **sh)
    alt = all(signs[i] != signs[i + 1] for i in range(len(signs) - 1))
    if len(rr) == 1:
        return Shape("pulse" if returns else "step", **sh)
    if len(rr) == 2 and alt and 0.5 <= durs[0] / durs[1] <= 2.0 and max(gaps) < 0.5 * durs[0]:
        return Shape("doublet", **sh)
    if len(rr) == 4 and alt:
        u = float(np.mean(durs[2:]))
        if _near(durs[0] / u, 3.0, 0.3) and _near(durs[1] / u, 2.0, 0.3):
            return Shape("3211", **sh)
    if len(rr) == 3 and alt and min(gaps) >= 0.5 and _near(durs[1] / durs[0], 2.0, 0.4):
        return Shape("bank_to_bank", **sh)
    if len(rr) >= 2:
        return Shape("multistep", **sh)
    return Shape("other", **sh)


def _noise(x: np.ndarray) -> float:
    return noise_sigma(x)


def _smooth_kind(ds: np.ndarray, dt: float, amp: float) -> str:
    """sweep, multisine or ramp for an input mostly in motion."""
    s = np.sign(ds[np.abs(ds) > 0.1 * amp])
    crossings = np.flatnonzero(np.diff(s) != 0)
    if len(crossings) < 3:
        return "ramp"
    iv = np.diff(crossings) * dt
    if len(iv) >= 5:
        rank = np.argsort(np.argsort(iv)).astype(float)  # Spearman: monotonic, not linear
        r = np.corrcoef(np.arange(len(iv)), rank)[0, 1]
        if abs(r) > 0.8:
            return "sweep"
    return "multisine"
