"""The compatibility sortie (issue 15): joint fit by filter error against output error, and
the sortie's design against the best single maneuver.

Truth: the compatibility sortie of ``benchmarks/compat_joint.py`` (``compat_plan``: three
clean legs, five each of phugoid, windup turn, roller coaster, bank-to-bank and Dutch roll,
calm air, COMPAT_ERRORS on the demo sensors), flown once per aircraft; the sensors' noise
redrawn per seed (as ``fly_sortie(seed=s)`` draws it) and the record cut at the true
maneuver times. Per seed the joint fit over the flight with the profile's sharing rules by
output error (``method="output_error"``) and by filter error (``method="filter_error"``:
output error first, then every maneuver through the Kalman filter with the gyro and
accelerometer noise as process noise, ``ingest/compatibility/joint_filter.py``).

Why: in output error the measured gyro and accelerometer signals are the kinematic model's
inputs; their noise is an error in the variables that the standard error's input-noise share
widens but does not remove (the jet's ``beta_scale``: mean 0.896 for 0.90, 19 SE of the mean
off over 50 seeds, 28 % of seeds within 2 SE, ``compat_joint.json``). Filter error models
that noise as process noise.

Figures per aircraft and method: worst scatter / mean reported SE over the shared
parameters (target 0.7-1.5), lowest fraction of seeds within 2 SE of the truth (>= 0.9),
largest |mean - truth| / SE of the mean (< 3), and ``beta_scale``'s and ``alpha_scale``'s
mean z; CPU time of the filter-error joint fit against output error's (baseline, the same
run), and the median over parameters of SE filter error / SE output error. Product path:
the sortie written and ingested as ``ftdb ingest`` does, fitted by ``run_joint(flight=...,
settings={"method": "filter_error"})`` (``ftdb records compat --joint --flight CMP-J01
--set method=filter_error``): largest |estimate - truth| / SE (<= 2).

Design (full run only): SE joint / best converged single maneuver under the single's
assumptions (``compat_joint._given_attitude(held=True)``: the joint SE conditional on the
attitude biases and on what that maneuver's check held; like for like), seed 0, as flown
and with every roller coaster flown a second time (the same calm-air trajectory, the
sensors' noise redrawn: ten roller coasters instead of five), and the unconditional ratio.

Run: ``python benchmarks/compat_sortie.py [--quick]`` (--quick: the light aircraft's short
compatibility sortie (two legs, ten maneuvers), noise seed 0 only, no Monte Carlo or design
figures, about 30 s CPU; full: both aircraft in two processes, SEEDS noise seeds each, about
8 min CPU for the jet; results/compat_sortie.json).
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import figure, run_group  # noqa: E402
from benchmarks.compat_joint import (  # noqa: E402
    _best_single,
    _catalog_run,
    _cut,
    _given_attitude,
    _ratios,
    _round,
    _sortie_truth,
    fly_compat_sortie,
)
from ingest.compatibility.joint import JointManeuver, fit_joint  # noqa: E402
from ingest.compatibility.sharing import ManeuverKey  # noqa: E402

SEEDS = 8
METHODS = ("output_error", "filter_error")


def _mc_figures(pre: str, method: str, rows: dict, truth: dict, seeds: int) -> list[dict]:
    """Scatter / SE, coverage of 2 SE and bias of one method's estimates over the seeds."""
    spread, bias, cover, z = {}, {}, {}, {}
    for k, r in rows.items():
        v, se = np.array(r).T
        spread[k] = float(np.std(v, ddof=1) / np.mean(se))
        bias[k] = abs(float(np.mean(v)) - truth[k]) / (float(np.mean(se)) / len(v) ** 0.5)
        cover[k] = float(np.mean(np.abs(v - truth[k]) < 2.0 * se))
        z[k] = float(np.mean((v - truth[k]) / se))
    hi, lo = max(spread, key=spread.get), min(spread, key=spread.get)
    worst = max(bias, key=bias.get)
    pre = f"{pre} {method.replace('_', ' ')}"
    return [
        figure(f"{pre}: Monte Carlo scatter / SE, worst", spread[hi], "1", 1.0, "0.7-1.5",
               all(0.7 <= x <= 1.5 for x in spread.values()), parameter=hi, seeds=seeds,
               lowest={lo: round(spread[lo], 2)}, scatter_over_se=_round(spread)),
        figure(f"{pre}: Monte Carlo within 2 SE, lowest", min(cover.values()), "fraction",
               0.95, ">= 0.9", min(cover.values()) >= 0.9, within_2se=_round(cover)),
        figure(f"{pre}: Monte Carlo |mean - truth| / SEM, worst", bias[worst], "1", None,
               "< 3", bias[worst] < 3.0, parameter=worst, bias_over_sem=_round(bias)),
        figure(f"{pre}: beta_scale mean z", z["beta_scale"], "1", None, "|z| < 0.5",
               abs(z["beta_scale"]) < 0.5, alpha_scale=round(z["alpha_scale"], 2),
               mean_z=_round(z)),
    ]  # fmt: skip


def design_figures(pre: str, items: list, again: list, config, sharing) -> list[dict]:
    """SE joint / best single (under the single's assumptions, and unconditional) for the
    sortie as flown and with the roller coasters of ``again`` added."""
    best = _best_single(items, config)
    extra = [JointManeuver(m.t, m.channels, ManeuverKey(len(items) + i + 1, 1, 1,
                                                        label=f"{m.key.label} again"))
             for i, m in enumerate(again) if m.key.label.startswith("roller_coaster")]  # fmt: skip
    figs = []
    for what, ms in (("as flown", items), ("roller coasters twice", [*items, *extra])):
        fit = fit_joint(ms, config=config, sharing=sharing)
        rs = _ratios(fit, best)
        held = _given_attitude(fit, best, tuple(rs), held=True)
        worst = max(held, key=held.get)
        figs.append(figure(
            f"{pre}, {what}: max SE joint / best single, the single's assumptions",
            held[worst], "1", 1.0, "<= 0.5", held[worst] <= 0.5, parameter=worst,
            maneuvers=len(ms), ratio_by_parameter=_round(held),
            unconditional=_round(rs)))  # fmt: skip
    return figs


def sortie_figures(aircraft: tuple[str, ...], seeds: int, quick: bool = False) -> list[dict]:
    """Per aircraft: the catalog fit by filter error (seed 0), then both methods over the
    noise seeds on the cut record."""
    from ftdb.sim.simulate import rng_streams

    figs = []
    for name in aircraft:
        plan, res, sensors, errors, truth, config, sharing = fly_compat_sortie(name, quick)
        pre = f"compat sortie {plan.name} ({name})"
        with tempfile.TemporaryDirectory(prefix="ftdb-compat-sortie-") as tmp:
            est, _, n_cat, cpu = _catalog_run(
                Path(tmp), plan, name, res, settings={"method": "filter_error"}
            )
        zc = {k: abs(v - truth.get(k, _sortie_truth(errors, k))) / se
              for k, (v, se) in est.items()}  # fmt: skip
        worst = max(zc, key=zc.get)
        figs.append(figure(f"{pre}, catalog, filter error: max |estimate - truth| / SE",
                           zc[worst], "1", None, "<= 2", zc[worst] <= 2.0, parameter=worst,
                           maneuvers=n_cat, cpu_s=round(cpu, 2), z=_round(zc)))  # fmt: skip
        rows: dict[str, dict[str, list]] = {m: {} for m in METHODS}
        cpus: dict[str, list[float]] = {m: [] for m in METHODS}
        ratios: list[float] = []
        for seed in range(seeds):
            measured = res.measured if seed == 0 else \
                sensors.measure(res.t, res.true, 50.0, rng_streams(seed)[1])  # fmt: skip
            items = _cut(res, measured)
            se_by: dict[str, dict[str, float]] = {}
            for method in METHODS:
                t0 = time.process_time()
                fit = fit_joint(items, config=dataclasses.replace(config, method=method),
                                sharing=sharing)  # fmt: skip
                cpus[method].append(time.process_time() - t0)
                se_by[method] = {p.name: p.std_error for p in fit.shared if p.free}
                for p in fit.shared:
                    if p.free:
                        truth.setdefault(p.name, _sortie_truth(errors, p.name))
                        rows[method].setdefault(p.name, []).append((p.value, p.std_error))
            common = se_by[METHODS[0]].keys() & se_by[METHODS[1]].keys()
            ratios.append(statistics.median(se_by["filter_error"][k] / se_by["output_error"][k]
                                            for k in common))  # fmt: skip
        oe, fe = statistics.median(cpus["output_error"]), statistics.median(cpus["filter_error"])
        z0 = {k: abs(r[0][0] - truth[k]) / r[0][1] for k, r in rows["filter_error"].items()}
        worst = max(z0, key=z0.get)
        figs += [
            figure(f"{pre}, filter error: max |estimate - truth| / SE", z0[worst], "1", None,
                   "<= 2", z0[worst] <= 2.0, parameter=worst, maneuvers=len(items),
                   z=_round(z0)),
            figure(f"{pre}: joint fit CPU, filter error", fe, "s", oe, "<= 20 s", fe <= 20.0,
                   maneuvers=len(items), record_s=round(float(res.t[-1] - res.t[0]), 1)),
            figure(f"{pre}: SE filter error / output error, median", statistics.median(ratios),
                   "1", 1.0, "<= 1", statistics.median(ratios) <= 1.0),
        ]  # fmt: skip
        if not quick:
            again = _cut(res, sensors.measure(res.t, res.true, 50.0, rng_streams(10_000)[1]))
            figs += design_figures(pre, _cut(res, res.measured), again, config, sharing)
        if seeds > 1:
            for method in METHODS:
                figs += _mc_figures(pre, method, rows[method], truth, seeds)
    return figs


def _sorties(aircraft: tuple[str, ...], seeds: int) -> list[dict]:
    """sortie_figures per aircraft, in parallel processes (at most 2)."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=2) as pool:
        jobs = [pool.submit(sortie_figures, (name,), seeds) for name in aircraft]
        return [f for job in jobs for f in job.result()]


def figures(quick: bool) -> list[dict]:
    if quick:
        return sortie_figures(("ftdb-light",), 1, quick=True)
    return _sorties(("ftdb-light", "ftdb-jet"), SEEDS)


if __name__ == "__main__":
    run_group("compat_sortie", figures, __doc__)
