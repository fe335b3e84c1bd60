"""Benchmark of the derivative estimators (analysis.estimation).

(a) accuracy: Monte Carlo over noise realisations of known-truth maneuvers (synthetic
    short-period 3211 and two lateral maneuvers): bias and scatter of each primary derivative,
    scatter / mean Cramer-Rao bound (target 0.7-1.5, an efficient estimator), and the
    equation-error coloured-residual standard error / Monte-Carlo scatter (target 0.5-2);
(b) speed: output error on a 30-s 50-Hz longitudinal maneuver and on a two-maneuver lateral
    case, median wall time beside scipy.optimize.least_squares with a finite-difference
    Jacobian on the same model, data and unknowns (target <= 1 s and faster than baseline);
(c) batch throughput of 200 maneuvers (quick: 40), 1 worker vs 2 processes (target >= 1.6x):
    ``benchmarks/estimation_batch.batch_figures``;
(fe) filter error in turbulence: Monte Carlo bias, CRB, noise estimates beside output error
    (``benchmarks/estimation_fem.fem_figures``);
(cb) coloured-residual corrected bounds: Monte-Carlo scatter of output error in turbulence
    over the corrected and the plain standard errors, and the CPU they add
    (``benchmarks/estimation_colored.colored_figures``).

    python benchmarks/estimation.py [--quick]

``--quick``: (a) over 10 runs of 12 s, (b) once, (cb) over 10 runs of 8 s; (c) and (fe) are
left to ``benchmarks/estimation_batch.py --quick`` and ``benchmarks/estimation_fem.py --quick``.

writes benchmarks/results/estimation.json ({"figures": [...]}, medians).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from analysis.estimation import equation_error, output_error  # noqa: E402
from analysis.estimation.output_error import _Problem  # noqa: E402
from analysis.estimation.simulation import constants_dict, prepare  # noqa: E402
from analysis.estimation.synthetic import (  # noqa: E402
    AIRCRAFT,
    lateral_maneuver,
    short_period_maneuver,
)
from benchmarks._common import figure, write_results  # noqa: E402
from benchmarks.estimation_colored import colored_figures  # noqa: E402
from benchmarks.estimation_fem import fem_figures  # noqa: E402

SP_PRIMARY = ("CLa", "Cma", "Cmq", "Cmde")
LAT_PRIMARY = ("CYb", "Clb", "Clp", "Clda", "Cnb", "Cnr", "Cndr")
SP_BIAS = ("q", "az")
LAT_BIAS = ("beta", "ay")
LAT_ABSENT = ("CYp", "CYda", "Cl0", "Cn0")


def _sp(seed: int, duration: float):
    return short_period_maneuver(np.random.default_rng(seed), duration=duration, name=f"sp{seed}")


def _lat(seed: int, duration: float):
    rng = np.random.default_rng(seed)
    m1, model, truth = lateral_maneuver(rng, duration=duration, name=f"a{seed}")
    m2, _, _ = lateral_maneuver(rng, duration=duration, name=f"r{seed}", order="rudder_first")
    return [m1, m2], model.with_parameters(absent=LAT_ABSENT), truth


def _realisation(case: str, s: int, duration: float) -> dict:
    """One noise realisation of section (a): output error, equation error (all equations;
    the short period's Cm equation also alone, coloured and plain), truth."""
    names, bias = (SP_PRIMARY, SP_BIAS) if case == "short_period" else (LAT_PRIMARY, LAT_BIAS)
    man, model, truth = _sp(s, duration) if case == "short_period" else _lat(1000 + s, duration)
    res = output_error(model, man, AIRCRAFT, bias_free=bias)
    ref = equation_error(model, man, AIRCRAFT)
    out = {"truth": truth, "est": [res.estimates[k] for k in names],
           "crb": [res.std_errors[k] for k in names],
           "base": [ref.estimates[k] for k in names],
           "base_se": [ref.std_errors[k] for k in names]}  # fmt: skip
    if case == "short_period":
        ee = equation_error(model, man, AIRCRAFT, equations=["Cm"])
        plain = equation_error(model, man, AIRCRAFT, equations=["Cm"], colored=False)
        out["ee"] = (ee.estimates["Cma"], ee.std_errors["Cma"], plain.std_errors["Cma"])
    return out


def accuracy(runs: int, duration: float) -> list[dict]:
    """Section (a), the realisations on 2 worker processes; the baseline of each figure:
    equation error (output error's start) on the same realisations, and for the
    coloured-residual SE the plain least-squares SE."""
    figs = []
    cases = (("short_period", SP_PRIMARY), ("lateral", LAT_PRIMARY))
    with ProcessPoolExecutor(max_workers=2) as ex:
        done = {c: list(ex.map(_realisation, [c] * runs, range(runs), [duration] * runs))
                for c, _ in cases}  # fmt: skip
    for case, names in cases:
        reals = done[case]
        truth = reals[-1]["truth"]
        est, crb, base, base_se = (
            {k: [r[part][i] for r in reals] for i, k in enumerate(names)}
            for part in ("est", "crb", "base", "base_se")
        )
        ee_est, ee_se, ee_plain_se = ([r["ee"][j] for r in reals if "ee" in r] for j in range(3))
        ratios, base_ratios = [], []
        for k in names:
            e, eb = np.array(est[k]), np.array(base[k])
            scatter = float(np.std(e, ddof=1))
            bias_rel = float((np.mean(e) - truth[k]) / abs(truth[k]))
            ratio = scatter / float(np.mean(crb[k]))
            ratios.append(ratio)
            b_bias = float((np.mean(eb) - truth[k]) / abs(truth[k]))
            b_ratio = float(np.std(eb, ddof=1)) / float(np.mean(base_se[k]))
            base_ratios.append(b_ratio)
            figs.append(
                figure(f"{case} {k} bias / |truth|", bias_rel, "1", b_bias, "|bias| < 0.02",
                       abs(bias_rel) < 0.02, scatter=scatter, truth=truth[k], runs=runs,
                       baseline_is="equation error, same realisations")
            )  # fmt: skip
            figs.append(
                figure(f"{case} {k} scatter / mean CRB", ratio, "1", b_ratio, "0.7-1.5",
                       0.7 <= ratio <= 1.5, runs=runs,
                       baseline_is="equation error: scatter / mean reported SE")
            )  # fmt: skip
        med = statistics.median(ratios)
        figs.append(
            figure(f"{case} median scatter / mean CRB", med, "1", statistics.median(base_ratios),
                   "0.7-1.5", 0.7 <= med <= 1.5, runs=runs,
                   baseline_is="equation error: scatter / mean reported SE")
        )  # fmt: skip
        if ee_est:
            sd = float(np.std(ee_est, ddof=1))
            r = float(np.mean(ee_se) / sd)
            figs.append(
                figure("equation error Cma coloured-residual SE / MC scatter", r, "1",
                       float(np.mean(ee_plain_se) / sd), "0.5-2", 0.5 <= r <= 2.0, runs=runs,
                       baseline_is="the plain least-squares SE / MC scatter")
            )  # fmt: skip
    return figs


def _scipy_baseline(model, mans, bias):
    """scipy.optimize.least_squares (2-point finite-difference Jacobian, trust-region
    reflective) on the same unknowns (parameters, x0, biases) with the weights 1/sqrt(R) of the
    output-error start, so both minimise the same weighted cost."""
    from scipy.optimize import least_squares

    c = constants_dict(AIRCRAFT)
    preps = [prepare(model, m) for m in mans]
    from analysis.estimation.output_error import start_values

    vals, _ = start_values(model, mans, c, None, "equation_error")
    prob = _Problem(model, preps, c, vals, True, bias, "linear", None, None, 1e-5)
    th0 = prob.initial()
    res0 = prob.residuals(th0)
    sd = np.sqrt(np.mean(np.concatenate(res0) ** 2, axis=0))

    def fun(th):
        return np.concatenate([(v / sd).ravel() for v in prob.residuals(th)])

    out = least_squares(fun, th0, method="trf", jac="2-point", x_scale="jac")
    return out


def speed(repeat: int) -> list[dict]:
    figs = []
    cases = (
        ("longitudinal 30 s 50 Hz", lambda: _sp(7, 30.0), SP_BIAS),
        ("lateral 2 x 30 s 50 Hz", lambda: _lat(7, 30.0), LAT_BIAS),
    )
    for name, make, bias in cases:
        man, model, truth = make()
        ours, cpu, base, iters = [], [], [], []
        for _ in range(repeat):
            c0, t0 = time.process_time(), time.perf_counter()
            res = output_error(model, man, AIRCRAFT, bias_free=bias)
            ours.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            iters.append(res.iterations)
        for _ in range(max(1, repeat // 4)):
            t0 = time.perf_counter()
            out = _scipy_baseline(model, man if isinstance(man, list) else [man], bias)
            base.append(time.perf_counter() - t0)
        t_ours, t_base = statistics.median(ours), statistics.median(base)
        figs.append(
            figure(f"output error wall time, {name}", t_ours, "s", t_base,
                   "<= 1 s and < baseline", t_ours <= 1.0 and t_ours < t_base,
                   cpu_s=statistics.median(cpu), iterations=statistics.median(iters),
                   baseline_nfev=int(out.nfev),
                   baseline_method="scipy.optimize.least_squares trf, 2-point jac")
        )  # fmt: skip
    return figs


def throughput(quick: bool) -> list[dict]:
    """Section (c): the batch job's throughput, 1 worker vs 2 (benchmarks/estimation_batch.py
    when present, else the in-process loop against a process pool below)."""
    try:
        from benchmarks.estimation_batch import batch_figures
    except ImportError:
        return _pool_throughput(20 if quick else 200)
    return batch_figures(quick)


def _one_job(seed: int) -> float:
    man, model, _ = short_period_maneuver(np.random.default_rng(seed), duration=10.0)
    res = output_error(model, man, AIRCRAFT, bias_free=SP_BIAS)
    return res.estimates["Cma"]


def _pool_throughput(n: int) -> list[dict]:
    seeds = list(range(5000, 5000 + n))
    t0 = time.perf_counter()
    serial = [_one_job(s) for s in seeds]
    t1 = time.perf_counter() - t0
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2) as ex:
        par = list(ex.map(_one_job, seeds, chunksize=max(1, n // 20)))
    t2 = time.perf_counter() - t0
    assert np.allclose(serial, par)
    speedup = t1 / t2
    return [
        figure(f"batch of {n} maneuvers, 1 worker", t1, "s", None, "-", True),
        figure(f"batch of {n} maneuvers, 2 processes speed-up", speedup, "x", None, ">= 1.6",
               speedup >= 1.6, serial_s=t1, parallel_s=t2, cpus=os.cpu_count())
    ]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller data, under a minute")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.quick:  # (c) and (fe): their own quick runs (estimation_batch, estimation_fem)
        figs = accuracy(runs=10, duration=12.0) + speed(repeat=1)
        figs += colored_figures(runs=10, duration=8.0)
    else:
        figs = accuracy(runs=30, duration=30.0) + speed(repeat=5) + throughput(False)
        figs += fem_figures(False)
        figs += colored_figures(runs=40, duration=12.0)
    name = "estimation_quick" if args.quick else "estimation"
    write_results(
        name,
        figs,
        quick=args.quick,
        wall_time_s=time.perf_counter() - t0,
        load_average=os.getloadavg(),
        note="the machine's 2 cores are shared with other work; wall times include its load",
    )


if __name__ == "__main__":
    main()
