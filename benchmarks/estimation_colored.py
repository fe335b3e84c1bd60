"""Coloured-residual corrected bounds: the autoregressive correction beside Morelli's.

Section (cb) of ``benchmarks/estimation.py`` (``colored_figures``) and, run alone
(``python benchmarks/estimation_colored.py [--quick]``, results ``estimation_colored.json``),
also a lateral output-error Monte Carlo and the textbook Monte Carlo of
``benchmarks/colored_monte_carlo.py``. Every figure is the scatter of the estimates over the
mean reported standard error (1 is right) for the method in use (``analysis.estimation
.colored``, ``method="ar"``) with, as baseline in the same run, Morelli's banded lag sum
(``method="morelli"``, the method before) computed from the same sensitivities and residuals.

- turbulent short period (``turbulent_short_period_maneuver``: a 0.5-deg first-order gust of
  0.5 s correlation time, white sensor noise; CL0 and Cm0 fixed at the truth, every output
  bias free): output error per realisation, medians over the primary derivatives;
- lateral (``lateral_maneuver`` without its white noise, AR(1) sensor errors rho 0.8 of 3x
  its noise levels on every output: coloured residuals of a 13-parameter, 5-output fit);
- textbook (regression on slowly varying regressors and a linear short-period output error,
  N = 400, AR(1) residuals at rho 0, 0.5, 0.8, 0.95): the worst parameter;
- the CPU the correction adds to each output-error fit (target under 10 %), both methods.

Targets: scatter / SE within 0.9-1.15 for the textbook cases (hundreds of draws); the
output-error Monte Carlos have tens of runs (sampling error of a scatter about 1/sqrt(2 runs):
11 % at 40), target 0.85-1.2 for their median.

    from benchmarks.estimation_colored import colored_figures
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from analysis.estimation.colored import std_from  # noqa: E402
from analysis.estimation.diagnostics import diagnose_output_error  # noqa: E402
from analysis.estimation.synthetic import (  # noqa: E402
    AIRCRAFT,
    LAT_NOISE,
    lateral_maneuver,
    turbulent_short_period_maneuver,
)
from benchmarks._common import figure, run_group  # noqa: E402
from benchmarks.colored_monte_carlo import ar1, output_error_mc, regression_mc  # noqa: E402

PRIMARY = ("CLa", "CLde", "Cma", "Cmq", "Cmde")
LAT_PRIMARY = ("CYb", "Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr")
LAT_ABSENT = ("CY0", "CYp", "CYda", "Cl0", "Cn0")


def _timed_correction():
    """Wrap output error's corrected_covariance: add up its CPU time, and compute Morelli's
    covariance from the same arguments (timed apart). Returns (undo, cpu {method: s}, last
    Morelli covariance)."""
    oe = sys.modules["analysis.estimation.output_error"]
    original = oe.corrected_covariance
    spent = {"ar": 0.0, "morelli": 0.0}
    last: dict[str, np.ndarray] = {}

    def timed(*args, **kwargs):
        c0 = time.process_time()
        try:
            return original(*args, **kwargs)
        finally:
            c1 = time.process_time()
            spent["ar"] += c1 - c0
            last["morelli"] = original(*args, **kwargs, method="morelli")[0]
            spent["morelli"] += time.process_time() - c1

    oe.corrected_covariance = timed

    def undo() -> None:
        oe.corrected_covariance = original

    return undo, spent, last


def _fits(make, primary, runs: int, diagnose: bool):
    """Per primary derivative estimates and plain / ar / morelli SEs over ``runs`` fits of
    ``make(seed) -> (maneuver, model, truth)``; CPU of the fits, the diagnostics and the
    corrections."""
    from analysis.estimation.output_error import output_error

    est = {k: [] for k in primary}
    se = {m: {k: [] for k in primary} for m in ("plain", "ar", "morelli")}
    fit_cpu, diag_cpu, orders = 0.0, 0.0, []
    undo, spent, last = _timed_correction()
    truth: dict[str, float] = {}
    try:
        for s in range(runs):
            man, model, truth = make(s)
            c0 = time.process_time()
            res = output_error(model, man, AIRCRAFT, bias_free=True)
            c1 = time.process_time()
            if diagnose:
                diagnose_output_error(res, model=model, maneuvers=[man], aircraft=AIRCRAFT)
            fit_cpu += c1 - c0
            diag_cpu += time.process_time() - c1
            orders.append(res.correction_lag)
            morelli = std_from(last["morelli"])
            for k in primary:
                est[k].append(res.estimates[k])
                se["plain"][k].append(res.std_errors[k])
                se["ar"][k].append(res.std_errors_corrected[k])
                se["morelli"][k].append(morelli[res.names.index(k)])
    finally:
        undo()
    ratio = {m: {k: float(np.std(est[k], ddof=1) / np.mean(se[m][k])) for k in primary}
             for m in se}  # fmt: skip
    bias = {k: float(np.mean(est[k]) - truth[k]) for k in primary}
    cpu = {"fit": fit_cpu, "diagnostics": diag_cpu, **spent}
    return ratio, bias, cpu, orders


def _oe_figures(label: str, ratio, bias, runs: int, extra: dict) -> list[dict]:
    figs = []
    for k, rc in ratio["ar"].items():
        figs.append(
            figure(f"{label} {k} scatter / mean corrected SE", rc, "1", ratio["morelli"][k],
                   "0.8-1.25", 0.8 <= rc <= 1.25, scatter_over_plain=ratio["plain"][k],
                   bias=bias[k], runs=runs)
        )  # fmt: skip
    med = {m: statistics.median(r.values()) for m, r in ratio.items()}
    figs.append(
        figure(f"{label} median scatter / mean corrected SE", med["ar"], "1", med["morelli"],
               "0.85-1.2 (baseline: Morelli's banded lag sum, same fits)",
               0.85 <= med["ar"] <= 1.2, scatter_over_plain=med["plain"], runs=runs, **extra)
    )  # fmt: skip
    return figs


def _cpu_figures(label: str, cpu: dict, runs: int, diagnose: bool) -> list[dict]:
    share, old = cpu["ar"] / cpu["fit"], cpu["morelli"] / cpu["fit"]
    figs = [
        figure(f"{label} corrected-bound CPU / output-error fit CPU", share, "1", old, "< 0.1",
               share < 0.1, correction_cpu_s=cpu["ar"], morelli_cpu_s=cpu["morelli"],
               fit_cpu_s=cpu["fit"], runs=runs)
    ]  # fmt: skip
    if diagnose:
        d = cpu["diagnostics"] / cpu["fit"]
        figs.append(figure("fit diagnostics CPU / output-error fit CPU", d, "1", None, "< 0.1",
                           d < 0.1, diagnostics_cpu_s=cpu["diagnostics"], runs=runs))  # fmt: skip
    return figs


def colored_figures(runs: int, duration: float) -> list[dict]:
    """Figures of section (cb) from ``runs`` turbulent short-period maneuvers of
    ``duration`` s."""

    def make(s: int):
        man, model, truth = turbulent_short_period_maneuver(
            np.random.default_rng(7000 + s), duration=duration, name=f"turb{s}"
        )
        return man, model.with_parameters(fixed={"CL0": truth["CL0"], "Cm0": truth["Cm0"]}), truth

    ratio, bias, cpu, orders = _fits(make, PRIMARY, runs, diagnose=True)
    figs = _oe_figures(
        "turbulent short period",
        ratio,
        bias,
        runs,
        {"duration_s": duration, "median_ar_order": statistics.median(orders)},
    )
    return figs + _cpu_figures("turbulent short period", cpu, runs, diagnose=True)  # fmt: skip


def lateral_figures(runs: int, duration: float, rho: float = 0.8) -> list[dict]:
    """Lateral output error with AR(1) sensor errors (``rho``, 3x the white noise levels)."""

    def make(s: int):
        man, model, truth = lateral_maneuver(np.random.default_rng(8000 + s), duration=duration,
                                             noise_scale=0.0, name=f"lat{s}")  # fmt: skip
        model = model.with_parameters(absent=LAT_ABSENT)
        scale = np.array([3.0 * LAT_NOISE[o] for o in model.outputs])
        v = ar1(np.random.default_rng(9000 + s), (man.n, len(model.outputs)), rho) * scale
        noisy = man.with_signals(**{o: man[o] + v[:, j] for j, o in enumerate(model.outputs)})
        return noisy, model, truth

    ratio, bias, cpu, orders = _fits(make, LAT_PRIMARY, runs, diagnose=False)
    label = f"lateral AR(1) rho {rho:g}"
    figs = _oe_figures(
        label,
        ratio,
        bias,
        runs,
        {"duration_s": duration, "median_ar_order": statistics.median(orders)},
    )
    return figs + _cpu_figures(label, cpu, runs, diagnose=False)  # fmt: skip


def textbook_figures(draws_ls: int, draws_oe: int) -> list[dict]:
    """Worst parameter's scatter / mean SE per textbook case and rho."""
    figs = []
    for label, fn, draws in (
        ("regression", regression_mc, draws_ls),
        ("short-period output error", output_error_mc, draws_oe),
    ):
        for rho in (0.0, 0.5, 0.8, 0.95):
            r = fn(rho, draws, seed=21)

            def worst(a: np.ndarray) -> float:
                return float(a[np.argmax(np.abs(a - 1.0))])

            new, old = worst(r["ar"]), worst(r["morelli"])
            figs.append(
                figure(f"textbook {label} AR(1) rho {rho:g}: worst scatter / mean SE", new, "1",
                       old, "0.9-1.15 (baseline: Morelli)", 0.9 <= new <= 1.15, draws=draws,
                       ar=r["ar"].tolist(), morelli=r["morelli"].tolist(),
                       plain=r["plain"].tolist())
            )  # fmt: skip
    return figs


def figures(quick: bool) -> list[dict]:
    """The standalone run: textbook, turbulent short period and lateral figures."""
    if quick:
        return (textbook_figures(150, 120) + colored_figures(runs=10, duration=8.0)
                + lateral_figures(runs=5, duration=20.0))  # fmt: skip
    return (textbook_figures(400, 300) + colored_figures(runs=40, duration=12.0)
            + lateral_figures(runs=30, duration=20.0))  # fmt: skip


if __name__ == "__main__":
    run_group("estimation_colored", figures, __doc__)
