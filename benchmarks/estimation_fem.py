"""Benchmark of filter error (analysis.estimation.filter_error) in turbulence.

Monte Carlo over seeds of the short-period 3211 flown through a first-order gust angle
(std 0.5 deg, correlation time 0.5 s; ``turbulent_short_period_maneuver``), sensor noise of
``SP_NOISE``. Figures, each beside a baseline measured in the same run on the same data:

- every derivative's |bias| / scatter (target < 0.5), baseline output error's;
- scatter / mean Cramer-Rao bound (target 0.7-1.5), baseline output error's;
- median measurement-noise std estimate / simulated sensor noise per output (target 0.7-1.3;
  az 0.5-1.6: its innovation is mostly turbulence response), baseline the high-frequency
  (Savitzky-Golay residual) estimate that starts R (``measurement_noise``);
- median process-noise f[alpha] / the gust's white intensity sigma_g sqrt(2/T) (0.8-1.2);
- median wall time, baseline output error's.

    python benchmarks/estimation_fem.py [--quick]

writes benchmarks/results/estimation_fem.json; ``fem_figures(quick)`` returns the figures
(``benchmarks/estimation.py`` calls it).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from analysis.estimation import EstimationError, output_error  # noqa: E402
from analysis.estimation.filter_error import filter_error, measurement_noise  # noqa: E402
from analysis.estimation.simulation import constants_dict, prepare  # noqa: E402
from analysis.estimation.synthetic import (  # noqa: E402
    AIRCRAFT,
    SP_NOISE,
    turbulent_short_period_maneuver,
)
from benchmarks._common import figure, run_group  # noqa: E402

NAMES = ("CLa", "Cma", "Cmq", "Cmde")
BIAS = ("q", "az")
GUST, CORR_TIME = np.radians(0.5), 0.5
NOISE_TARGET = {"alpha": (0.7, 1.3), "q": (0.7, 1.3), "az": (0.5, 1.6)}


def _runs(runs: int, duration: float) -> dict:
    out: dict = {"fe": [], "oe": [], "hf": [], "t_fe": [], "t_oe": [], "failed": []}
    c = constants_dict(AIRCRAFT)
    for s in range(runs):
        man, model, truth = turbulent_short_period_maneuver(
            np.random.default_rng(100 + s), duration=duration, gust_alpha=GUST,
            corr_time=CORR_TIME,
        )  # fmt: skip
        out["truth"], out["outputs"] = truth, model.outputs
        t0 = time.perf_counter()
        try:
            out["fe"].append(filter_error(model, man, AIRCRAFT, bias_free=BIAS, max_iter=40))
        except EstimationError as exc:
            out["failed"].append(f"seed {100 + s}: {exc}")
            continue
        out["t_fe"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        # the baseline may stall in turbulence: its last iterate counts, flagged
        out["oe"].append(output_error(model, man, AIRCRAFT, bias_free=BIAS,
                                      raise_on_max_iter=False))  # fmt: skip
        out["t_oe"].append(time.perf_counter() - t0)
        out["hf"].append(np.sqrt(np.diag(measurement_noise([prepare(model, man, constants=c)]))))
    return out


def _bias_scatter(results, truth: float, name: str) -> tuple[float, float, float, float]:
    e = np.array([r.estimates[name] for r in results])
    crb = float(np.mean([r.std_errors[name] for r in results]))
    scatter = float(np.std(e, ddof=1))
    bias = float(np.mean(e) - truth)
    return abs(bias) / scatter, scatter / crb, bias, scatter


def fem_figures(quick: bool) -> list[dict]:
    """The filter-error figures (quick: 4 runs of 10 s; else 20 runs of 20 s)."""
    runs, duration = (4, 10.0) if quick else (20, 20.0)
    mc = _runs(runs, duration)
    runs = len(mc["fe"])  # the runs that gave an estimate (failures listed on the last figure)
    truth, figs = mc["truth"], []
    for k in NAMES:
        b_fe, r_fe, bias, scatter = _bias_scatter(mc["fe"], truth[k], k)
        b_oe, r_oe, bias_oe, scatter_oe = _bias_scatter(mc["oe"], truth[k], k)
        figs.append(
            figure(f"filter error {k} |bias| / scatter", b_fe, "1", b_oe, "< 0.5", b_fe < 0.5,
                   bias=bias, scatter=scatter, truth=truth[k], runs=runs,
                   baseline_method="output error", baseline_bias=bias_oe,
                   baseline_scatter=scatter_oe)
        )  # fmt: skip
        figs.append(
            figure(f"filter error {k} scatter / mean CRB", r_fe, "1", r_oe, "0.7-1.5",
                   0.7 <= r_fe <= 1.5, runs=runs, baseline_method="output error")
        )  # fmt: skip
    for j, out in enumerate(mc["outputs"]):
        ratio = statistics.median(r.measurement_noise_std[out] / SP_NOISE[out] for r in mc["fe"])
        base = statistics.median(h[j] / SP_NOISE[out] for h in mc["hf"])
        lo, hi = NOISE_TARGET[out]
        figs.append(
            figure(f"filter error measurement-noise std / true, {out}", ratio, "1", base,
                   f"{lo}-{hi}", lo <= ratio <= hi, runs=runs,
                   baseline_method="high-frequency residual (the start value of R)")
        )  # fmt: skip
    intensity = GUST * np.sqrt(2.0 / CORR_TIME)
    f_ratio = statistics.median(r.process_noise["alpha"] / intensity for r in mc["fe"])
    figs.append(
        figure("filter error process noise f[alpha] / gust intensity", f_ratio, "1", None,
               "0.8-1.2", 0.8 <= f_ratio <= 1.2, runs=runs, intensity=intensity,
               f_q_median=statistics.median(r.process_noise["q"] for r in mc["fe"]))
    )  # fmt: skip
    t_fe, t_oe = statistics.median(mc["t_fe"]), statistics.median(mc["t_oe"])
    conv = sum(r.converged for r in mc["fe"])
    oe_conv = sum(r.converged for r in mc["oe"])
    figs.append(
        figure(f"filter error wall time, short period {duration:g} s 50 Hz", t_fe, "s", t_oe,
               "-", conv == runs, converged=conv, runs=runs, failed=mc["failed"],
               baseline_method="output error", baseline_converged=oe_conv,
               iterations=statistics.median(r.iterations for r in mc["fe"]))
    )  # fmt: skip
    return figs


if __name__ == "__main__":
    run_group("estimation_fem", fem_figures, __doc__)
