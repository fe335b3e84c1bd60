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

Speed (issue 19's demo case), each beside the filter error of ``BASELINE_COMMIT`` (the code
before the fast paths: its filter_error.py and kalman.py over the current tree, in a
subprocess, as the current code in another, on the same data): the demo's lateral runs
(ftdb-light's Dutch roll + aileron doublet per flight condition, written, ingested and run
through the derivatives job as ``benchmarks/estimation_truth.py`` does; full: both aircraft,
three conditions each) and the short periods above. Figures: median estimator CPU per lateral
run (target: half the baseline's or less), the same for the short periods, per lateral run
CPU of filter error / output error (baseline the old filter error's), the largest change of
an estimate in its standard errors and of a standard error (target <= 0.05 SE), and the
iterations (target: the baseline's or fewer).

    python benchmarks/estimation_fem.py [--quick]

writes benchmarks/results/estimation_fem.json; ``fem_figures(quick)`` returns the figures
(``benchmarks/estimation.py`` calls it).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import json  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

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
BASELINE_COMMIT = "6cf97d8"  # the last commit before the fast paths of filter error
FAST_PATHS = ("analysis/estimation/filter_error.py", "analysis/estimation/kalman.py")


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
    return figs + speed_figures(quick)


def _baseline_tree(where: Path) -> Path:
    """The current ``analysis`` package with FAST_PATHS as of BASELINE_COMMIT, under where."""
    shutil.copytree(ROOT / "analysis", where / "analysis",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    for rel in FAST_PATHS:
        old = subprocess.run(["git", "show", f"{BASELINE_COMMIT}:{rel}"], cwd=ROOT, check=True,
                             capture_output=True, text=True).stdout  # fmt: skip
        (where / rel).write_text(old)
    return where


def _worker(root: str, out: str, short: int) -> None:
    """In a subprocess (``analysis`` imported from the tree under test first): every lateral
    run of the demo catalog at ``root`` by the derivatives job, fem then oe, and ``short``
    turbulent short periods by filter error; estimator CPU, estimates, SEs, iterations."""
    import importlib

    # the modules (analysis.estimation exports functions of the same names)
    fe_mod = importlib.import_module("analysis.estimation.filter_error")
    oe_mod = importlib.import_module("analysis.estimation.output_error")
    from analysis.jobs.derivatives import run_derivatives
    from benchmarks.estimation_truth import runs
    from ftdb.catalog import Catalog
    from ftdb.settings import load_settings

    calls: list[tuple[str, float, object]] = []  # (estimator, CPU [s], result)

    def timed(fn, name: str):
        def call(*args, **kwargs):
            t0 = time.process_time()
            out = fn(*args, **kwargs)
            calls.append((name, time.process_time() - t0, out))
            return out

        return call

    fe_mod.filter_error = timed(fe_mod.filter_error, "fem")
    oe_mod.output_error = timed(oe_mod.output_error, "oe")
    r = Path(root)
    cat = Catalog(load_settings(url=f"sqlite:///{(r / 'catalog.db').as_posix()}",
                                data=(r / "store").as_posix()))  # fmt: skip
    truth = {p.name.split(".")[0]: json.loads(p.read_text())
             for p in (r / "truth").glob("*.truth.json")}  # fmt: skip
    res: dict = {"lateral": [], "short": [], "module": fe_mod.__file__}
    for ids, model, _ in runs(cat, truth, "new"):
        if model != "lateral":
            continue
        row = {}
        for method in ("fem", "oe"):  # the job may call estimators for its checks too
            calls.clear()
            t0 = time.process_time()
            run_derivatives(cat, ids, model=model, method=method, store_series=False)
            job = time.process_time() - t0
            own = [(c, r) for name, c, r in calls if name == method]
            row[method] = {"cpu": sum(c for c, _ in own), "job_cpu": job,
                           "estimates": own[0][1].estimates, "std_errors": own[0][1].std_errors,
                           "iterations": int(own[0][1].iterations)}  # fmt: skip
        res["lateral"].append(row)
    cat.close()
    for s in range(short):
        man, model, _ = turbulent_short_period_maneuver(
            np.random.default_rng(100 + s), duration=10.0, gust_alpha=GUST, corr_time=CORR_TIME
        )
        calls.clear()
        fe = fe_mod.filter_error(model, man, AIRCRAFT, bias_free=BIAS, max_iter=40)
        res["short"].append({"cpu": calls[-1][1], "estimates": fe.estimates,
                             "std_errors": fe.std_errors, "iterations": fe.iterations})  # fmt: skip
    Path(out).write_text(json.dumps(res))


def _run_worker(tree: Path, root: Path, short: int) -> dict:
    """``_worker`` in a fresh interpreter with ``analysis`` from ``tree``."""
    out = root / f"worker-{tree.name}.json"
    code = (f"import sys; sys.path[:0] = [{str(tree)!r}, {str(ROOT)!r}]; import analysis; "
            f"from benchmarks.estimation_fem import _worker; "
            f"_worker({str(root)!r}, {str(out)!r}, {short})")  # fmt: skip
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    return json.loads(out.read_text())


def _changes(new: list[dict], old: list[dict]) -> tuple[float, float, int]:
    """Largest |estimate change| / SE, largest relative SE change and the largest excess of
    iterations over the baseline's, over matching runs."""
    dz, dse, dit = 0.0, 0.0, -(10**9)
    for a, b in zip(new, old, strict=True):
        for k, se in b["std_errors"].items():
            dz = max(dz, abs(a["estimates"][k] - b["estimates"][k]) / se)
            dse = max(dse, abs(a["std_errors"][k] / se - 1.0))
        dit = max(dit, int(a["iterations"]) - int(b["iterations"]))
    return dz, dse, dit


def speed_figures(quick: bool) -> list[dict]:
    """Filter error's CPU on the demo's lateral runs and the short periods, beside the code
    of BASELINE_COMMIT on the same data (see the module docstring)."""
    from benchmarks.estimation_truth import build

    short = 2 if quick else 6
    with tempfile.TemporaryDirectory(prefix="ftdb-fem-speed-") as tmp:
        root = Path(tmp)
        cat, _ = build(root / "demo", quick)
        cat.close()
        cur = root / "current"
        shutil.copytree(ROOT / "analysis", cur / "analysis",
                        ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
        base = _baseline_tree(root / "baseline")
        new, old = (_run_worker(t, root / "demo", short) for t in (cur, base))
    lat_new = [r["fem"]["cpu"] for r in new["lateral"]]
    lat_old = [r["fem"]["cpu"] for r in old["lateral"]]
    lat_oe = [r["oe"]["cpu"] for r in new["lateral"]]
    t_new, t_old, t_oe = (statistics.median(x) for x in (lat_new, lat_old, lat_oe))
    j_new, j_old, j_oe = (statistics.median(r[m]["job_cpu"] for r in d["lateral"])
                          for d, m in ((new, "fem"), (old, "fem"), (new, "oe")))  # fmt: skip
    sp_new = statistics.median(r["cpu"] for r in new["short"])
    sp_old = statistics.median(r["cpu"] for r in old["short"])
    dz, dse, dit = _changes([r["fem"] for r in new["lateral"]] + new["short"],
                            [r["fem"] for r in old["lateral"]] + old["short"])  # fmt: skip
    n_lat = len(lat_new)
    base = f"filter error of {BASELINE_COMMIT}"
    return [
        figure("filter error CPU per demo lateral run (Dutch roll + aileron doublet)", t_new,
               "s", t_old, "<= 0.5 x baseline", t_new <= 0.5 * t_old, runs=n_lat,
               speedup=t_old / t_new, each=lat_new, baseline_each=lat_old,
               baseline_method=base),
        figure("filter error / output error CPU per demo lateral run", t_new / t_oe, "1",
               t_old / t_oe, "-", True, output_error_cpu=t_oe, output_error_each=lat_oe,
               runs=n_lat, baseline_method=f"{base} / output error"),
        figure("derivatives job CPU per demo lateral run, fem / oe", j_new / j_oe, "1",
               j_old / j_oe, "-", True, fem_job_cpu=j_new, oe_job_cpu=j_oe,
               baseline_fem_job_cpu=j_old, runs=n_lat,
               baseline_method=f"job with the {base} / job by output error"),
        figure("filter error CPU per short period, turbulent, 10 s 50 Hz", sp_new, "s", sp_old,
               "< baseline", sp_new < sp_old, runs=len(new["short"]), speedup=sp_old / sp_new,
               baseline_method=base),
        figure("filter error largest estimate change vs baseline", dz, "SE", None, "<= 0.05",
               dz <= 0.05, largest_std_error_change=dse, runs=n_lat + len(new["short"]),
               baseline_method=base),
        figure("filter error iterations over the baseline's (largest)", float(dit), "1", None,
               "<= 0", dit <= 0, iterations=[r["fem"]["iterations"] for r in new["lateral"]]
               + [r["iterations"] for r in new["short"]], baseline_iterations=[
                   r["fem"]["iterations"] for r in old["lateral"]]
               + [r["iterations"] for r in old["short"]], baseline_method=base),
    ]  # fmt: skip


if __name__ == "__main__":
    run_group("estimation_fem", fem_figures, __doc__)
