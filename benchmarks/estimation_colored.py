"""Benchmark section (cb) of ``benchmarks/estimation.py``: coloured-residual corrected bounds.

Monte Carlo over turbulent short-period maneuvers (``turbulent_short_period_maneuver``: a
0.5-deg first-order gust with 0.5 s correlation time, white sensor noise; CL0 and Cm0 fixed at
the truth, every output bias free): output error per realisation, then per primary
derivative the scatter of the estimates over the mean reported standard error, for the plain
Cramer-Rao bounds and for the coloured-residual corrected ones (target: scatter / corrected
within 0.7-1.5 where scatter / plain falls outside; medians over the derivatives). Also the
CPU the correction and the diagnostics add to each fit (target: under 10 % of the fit).

    from benchmarks.estimation_colored import colored_figures
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from analysis.estimation.diagnostics import diagnose_output_error
from analysis.estimation.synthetic import AIRCRAFT, turbulent_short_period_maneuver
from benchmarks._common import figure

PRIMARY = ("CLa", "CLde", "Cma", "Cmq", "Cmde")


def _timed_correction():
    """Wrap output error's corrected_covariance to add up its CPU time; returns (undo, total)."""
    oe = sys.modules["analysis.estimation.output_error"]
    original = oe.corrected_covariance
    spent = [0.0]

    def timed(*args, **kwargs):
        c0 = time.process_time()
        try:
            return original(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - c0

    oe.corrected_covariance = timed

    def undo() -> None:
        oe.corrected_covariance = original

    return undo, spent


def colored_figures(runs: int, duration: float) -> list[dict]:
    """Figures of section (cb) from ``runs`` maneuvers of ``duration`` s."""
    from analysis.estimation.output_error import output_error

    est = {k: [] for k in PRIMARY}
    plain = {k: [] for k in PRIMARY}
    corrected = {k: [] for k in PRIMARY}
    fit_cpu, diag_cpu, lags = 0.0, 0.0, []
    undo, correction_cpu = _timed_correction()
    truth: dict[str, float] = {}
    try:
        for s in range(runs):
            man, model, truth = turbulent_short_period_maneuver(
                np.random.default_rng(7000 + s), duration=duration, name=f"turb{s}"
            )
            model = model.with_parameters(fixed={"CL0": truth["CL0"], "Cm0": truth["Cm0"]})
            c0 = time.process_time()
            res = output_error(model, man, AIRCRAFT, bias_free=True)
            c1 = time.process_time()
            diagnose_output_error(res, model=model, maneuvers=[man], aircraft=AIRCRAFT)
            fit_cpu += c1 - c0
            diag_cpu += time.process_time() - c1
            lags.append(res.correction_lag)
            for k in PRIMARY:
                est[k].append(res.estimates[k])
                plain[k].append(res.std_errors[k])
                corrected[k].append(res.std_errors_corrected[k])
    finally:
        undo()
    figs, r_plain, r_corr = [], [], []
    for k in PRIMARY:
        scatter = float(np.std(est[k], ddof=1))
        rp = scatter / float(np.mean(plain[k]))
        rc = scatter / float(np.mean(corrected[k]))
        r_plain.append(rp)
        r_corr.append(rc)
        figs.append(
            figure(f"turbulent short period {k} scatter / mean corrected SE", rc, "1", None,
                   "0.7-1.5", 0.7 <= rc <= 1.5, scatter_over_plain=rp, scatter=scatter,
                   truth=truth[k], bias=float(np.mean(est[k]) - truth[k]), runs=runs)
        )  # fmt: skip
    med_c, med_p = statistics.median(r_corr), statistics.median(r_plain)
    figs.append(
        figure("turbulent short period median scatter / mean corrected SE", med_c, "1", med_p,
               "0.7-1.5 (baseline: scatter / plain CRB, outside 0.7-1.5)",
               0.7 <= med_c <= 1.5 and not 0.7 <= med_p <= 1.5, runs=runs,
               duration_s=duration, median_lag_samples=statistics.median(lags))
    )  # fmt: skip
    share = correction_cpu[0] / fit_cpu
    figs.append(
        figure("corrected-bound CPU / output-error fit CPU", share, "1", None, "< 0.1",
               share < 0.1, correction_cpu_s=correction_cpu[0], fit_cpu_s=fit_cpu, runs=runs)
    )  # fmt: skip
    figs.append(
        figure("fit diagnostics CPU / output-error fit CPU", diag_cpu / fit_cpu, "1", None,
               "< 0.1", diag_cpu / fit_cpu < 0.1, diagnostics_cpu_s=diag_cpu, runs=runs)
    )  # fmt: skip
    return figs
