"""Monte Carlo benchmark of the data-compatibility check (ingest.compatibility).

Truth: kinematically exact synthetic maneuvers (ingest.compatibility.synthetic, 60 s at 50 Hz,
pitch/roll/yaw doublets and a 15 m/s speed change, lever arms, injected biases and scale
factors) with fresh seeded white noise per run; optionally the 6-DOF simulation (ftdb.sim,
demo sensors with enlarged errors, noise re-drawn by the simulation seed).

Scenarios: ``outputs`` (noise on the air-data and attitude outputs only), ``inputs`` (also
tactical-grade noise on accelerometers and gyros, standard errors with the input-noise share),
``inputs-plain`` (same data, plain Cramér-Rao bounds M^-1, for contrast), ``sim6dof``.

Figures: per parameter, Monte-Carlo scatter / mean reported standard error (efficiency and
calibration, target 0.7..1.5; Klein & Morelli 2006 ch. 6: an efficient estimator's scatter
matches its Cramér-Rao bound), |mean - truth| / standard error of the mean (bias, target < 3),
and the median CPU time of one 60-s reconstruction (target < 1 s): the 50-Hz Monte-Carlo
maneuver, and the ingest benchmark's maneuver (benchmarks/ingest.py: 100 Hz, inertial
velocities and wind, 22 parameters, noise-free altitude as derived there from simulated
pressures), the latter in this process's BLAS threading (no OPENBLAS_NUM_THREADS needed: the
fit keeps its matrix products below OpenBLAS' threading threshold).

6-DOF part: 100 seeds (0..99). Over 30 runs a calibrated estimator's scatter / SE falls
outside 0.74..1.26 one time in twenty per parameter (0.86..1.14 over 100; ``calibrated_95``
in each figure). Seeds 0..29 gave q_bias scatter / SE 0.57 and a p_bias mean 3.0 SEs of the
mean from the truth; the same seeds' recorded gyro noise projected on the estimates' exact
linear response to it gives 0.58 and 3.04, and seeds 0..99 give 0.89 and 0.96 SEs of the
mean: the draws, not the check. The ``model error`` figure is the deterministic part: one
flight without input noise and with 1/100 of the output noise, |estimate - truth| over the
mean reported SE (the model's own error, or a parameter the simulation defines differently).
Open miss over 100 seeds: alpha_scale and beta_scale lie low by about 0.2 and 0.13 SE per run
(antithetic pairs of injected input noise: -0.21 +- 0.04 and -0.13 +- 0.01; 0.03 from the
output noise), the errors-in-variables bias of output error with noisy inputs: the modelled
flow angle that the scale multiplies carries the integrated gyro and accelerometer noise.
The estimator can remove it (``fit_output_error(input_noise_bias=True)``, to -0.00 and -0.05
on the same pairs); it is off by default, as here.

Run: ``python benchmarks/compat.py [--quick] [--runs N] [--sim-runs N]`` (``--quick``: 12
synthetic and 3 6-DOF runs, results/compat_quick.json; with ``--runs`` or ``--sim-runs``
results/compat_custom.json, so that a partial run does not replace results/compat.json).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import figure, median_time, write_results  # noqa: E402
from ingest.compatibility import CompatibilityConfig, SensorGeometry, reconstruct  # noqa: E402
from ingest.compatibility.synthetic import kinematic_flight  # noqa: E402

GEO = SensorGeometry(
    alpha_vane=(4.0, 0.5, -0.3), beta_vane=(4.0, 0.0, -0.5), accelerometer=(0.5, 0.2, 0.1)
)
ERRORS = {
    "ax_bias": 0.1, "ay_bias": -0.05, "az_bias": 0.2,
    "p_bias": 0.002, "q_bias": -0.003, "r_bias": 0.001,
    "alpha_bias": 0.01, "alpha_scale": 1.1, "beta_bias": -0.005, "beta_scale": 0.95,
    "vtas_bias": 2.0, "vtas_scale": 1.03,
}  # fmt: skip
INPUT_NOISE = {"p": 5e-4, "q": 5e-4, "r": 5e-4, "ax": 0.01, "ay": 0.01, "az": 0.01}


def _synthetic_runs(runs: int, input_noise: bool) -> dict[str, dict[str, list[float]]]:
    out: dict[str, dict[str, list[float]]] = {}
    for seed in range(1000, 1000 + runs):
        flight = kinematic_flight(
            geometry=GEO, errors=ERRORS, speed_change=15.0, seed=seed,
            noise=INPUT_NOISE if input_noise else None,
        )  # fmt: skip
        ch = {k: v for k, v in flight.measured.items() if k not in ("vn", "ve", "vd")}
        configs = {"inputs": 24, "inputs-plain": 0} if input_noise else {"outputs": 24}
        for label, draws in configs.items():
            res = reconstruct(
                flight.t, ch, config=CompatibilityConfig(geometry=GEO, input_noise_draws=draws)
            )
            acc = out.setdefault(label, {})
            for name in ERRORS:
                p = res.parameter(name)
                acc.setdefault(name, []).append(p.value)
                acc.setdefault(name + ".se", []).append(p.std_error)
    return out


def _sim_setup():
    """The 6-DOF maneuver: aircraft, trim, inputs, sensors, geometry and the injected errors."""
    from ftdb import sim

    deg = math.pi / 180.0
    base = sim.demo_sensors("ftdb-light")
    errors = dict(base.errors)
    errors["alpha_vane"] = sim.ChannelError(bias=1.5 * deg, scale=1.10, noise=0.05 * deg)
    errors["az"] = sim.ChannelError(bias=0.2, noise=0.03)
    errors["q"] = sim.ChannelError(bias=0.3 * deg, noise=0.05 * deg)
    sensors = sim.SensorModel(
        errors=errors, alpha_vane_position=base.alpha_vane_position,
        beta_vane_position=base.beta_vane_position, accel_position=base.accel_position,
    )  # fmt: skip
    src = {"ax_bias": ("ax", "bias"), "ay_bias": ("ay", "bias"), "az_bias": ("az", "bias"),
           "p_bias": ("p", "bias"), "q_bias": ("q", "bias"), "r_bias": ("r", "bias"),
           "alpha_bias": ("alpha_vane", "bias"), "alpha_scale": ("alpha_vane", "scale"),
           "beta_bias": ("beta_vane", "bias"), "beta_scale": ("beta_vane", "scale"),
           "vtas_bias": ("vtas", "bias"), "vtas_scale": ("vtas", "scale"),
           "theta_bias": ("theta", "bias"), "phi_bias": ("phi", "bias"),
           "psi_bias": ("psi", "bias")}  # fmt: skip
    truth = {k: float(getattr(sensors.error(c), a)) for k, (c, a) in src.items()}
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    inp = sim.inputs
    inputs = {
        "de": lambda t: (
            inp.multistep(t, t0=2.0, dt=0.5, amplitude=0.03)
            + inp.doublet(t, t0=40.0, dt=1.0, amplitude=0.02)
        ),
        "da": lambda t: (
            inp.doublet(t, t0=12.0, dt=1.5, amplitude=0.08)
            + inp.doublet(t, t0=45.0, dt=1.0, amplitude=-0.06)
        ),
        "dr": lambda t: inp.doublet(t, t0=22.0, dt=1.5, amplitude=0.08),
        "throttle": lambda t: inp.pulse(t, t0=28.0, width=8.0, amplitude=0.25),
    }
    geometry = SensorGeometry(
        alpha_vane=base.alpha_vane_position, beta_vane=base.beta_vane_position,
        accelerometer=base.accel_position,
    )  # fmt: skip
    return ac, tp, inputs, sensors, geometry, truth


def _sim_fit(setup, sensors, seed: int) -> dict[str, tuple[float, float]]:
    """One 6-DOF flight with ``sensors`` and its reconstruction: name -> (value, SE)."""
    from ftdb import sim

    ac, tp, inputs, _, geometry, truth = setup
    res = sim.simulate(
        ac, tp, duration=60.0, inputs=inputs, sensors=sensors, seed=seed, wind=(4.0, -3.0, 0.0)
    )
    tf, fast = res.measured["fast"]
    tg, gps = res.measured["gps"]
    ch = {k: fast[k] for k in ("ax", "ay", "az", "p", "q", "r", "alpha_vane", "beta_vane",
                               "vtas", "phi", "theta", "psi", "h")}  # fmt: skip
    idx = np.searchsorted(tf, tg)
    for k in ("vn", "ve", "vd"):
        a = np.full(len(tf), np.nan)
        a[idx] = gps[k]
        ch[k] = a
    fit = reconstruct(tf, ch, config=CompatibilityConfig(geometry=geometry, attitude_biases=True))
    return {n: (fit.parameter(n).value, fit.parameter(n).std_error) for n in truth}


def _sim_runs(runs: int) -> tuple[dict[str, dict[str, list[float]]], dict[str, float]]:
    setup = _sim_setup()
    sensors, truth = setup[3], setup[5]
    acc: dict[str, list[float]] = {}
    for seed in range(runs):
        for name, (value, se) in _sim_fit(setup, sensors, seed).items():
            acc.setdefault(name, []).append(value)
            acc.setdefault(name + ".se", []).append(se)
    return {"sim6dof": acc}, truth


def _sim_model_error(acc: dict[str, list[float]]) -> dict:
    """The deterministic part of the 6-DOF estimates: one flight with the same sensor errors,
    no input noise and 1/100 of the output noise, |estimate - truth| per parameter over the
    mean reported standard error of the Monte-Carlo runs (the model's own error and any
    difference between the simulation's and the check's definition of a parameter)."""
    from ftdb import sim

    setup = _sim_setup()
    sensors, truth = setup[3], setup[5]
    inputs = {"ax", "ay", "az", "p", "q", "r"}
    quiet = {
        c: sim.ChannelError(bias=e.bias, scale=e.scale, noise=0.0 if c in inputs else e.noise / 100)
        for c, e in sensors.errors.items()
    }
    quiet_sensors = sim.SensorModel(
        errors=quiet, alpha_vane_position=sensors.alpha_vane_position,
        beta_vane_position=sensors.beta_vane_position, accel_position=sensors.accel_position,
    )  # fmt: skip
    est = _sim_fit(setup, quiet_sensors, 0)
    err = {n: abs(est[n][0] - truth[n]) / float(np.mean(acc[n + ".se"])) for n in truth}
    worst = max(err, key=lambda n: err[n])
    return figure(
        "sim6dof model error: max |estimate - truth| / mean reported SE (no input noise, "
        "1/100 output noise)", err[worst], "1", None, "< 0.1", err[worst] < 0.1,
        worst=worst, per_parameter=err,
    )  # fmt: skip


def _ratio_range(runs: int) -> list[float]:
    """95 % range of MC scatter / SE over ``runs`` runs for an estimator whose reported SE is
    exact (chi-square with runs - 1 degrees of freedom): how far a calibrated one strays."""
    from scipy.stats import chi2

    dof = runs - 1
    return [float(np.sqrt(chi2.ppf(q, dof) / dof)) for q in (0.025, 0.975)]


def _figures(label: str, acc: dict[str, list[float]], truth: dict[str, float]) -> list[dict]:
    figs = []
    for name, true in truth.items():
        vals = np.asarray(acc[name])
        se = float(np.mean(acc[name + ".se"]))
        scatter = float(np.std(vals, ddof=1))
        ratio = scatter / se
        figs.append(
            figure(
                f"{label} {name} MC scatter / reported SE",
                ratio,
                "1",
                1.0,
                "0.7..1.5",
                0.7 <= ratio <= 1.5 or label == "inputs-plain",
                runs=len(vals),
                calibrated_95=_ratio_range(len(vals)),
                scatter=scatter,
                mean_se=se,
            )  # fmt: skip
        )
        z = abs(float(np.mean(vals)) - true) / (scatter / math.sqrt(len(vals)))
        figs.append(figure(f"{label} {name} |mean - truth| / SE of mean", z, "1", None, "< 3",
                           z < 3.0, mean=float(np.mean(vals)), truth=true))  # fmt: skip
    return figs


# CPU time of the same maneuver with the code before the speed-up (commit 06e5f29: finite-
# difference sensitivities, no floor on R, threaded BLAS products): median of 3 (4.5 5.4
# 9.1 s), process_time, shared 2-core machine, default OpenBLAS threads; 11 iterations, not
# converged, verdict warn. (The ingest benchmark's own maneuvers took 4.7-8.5 s each.)
INGEST_MANEUVER_BEFORE_S = 5.4


def _cpu(fn, repeat: int = 7) -> float:
    fn()
    cpu = []
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        cpu.append(time.process_time() - c0)
    return float(np.median(cpu))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 synthetic, 3 6-DOF runs")
    ap.add_argument("--runs", type=int, default=None, help="synthetic Monte-Carlo runs (100)")
    ap.add_argument("--sim-runs", type=int, default=None, help="6-DOF runs (100; 0 to skip)")
    args = ap.parse_args(argv)
    runs = args.runs if args.runs is not None else (12 if args.quick else 100)
    sim_runs = args.sim_runs if args.sim_runs is not None else (3 if args.quick else 100)
    t_start = time.perf_counter()
    flight = kinematic_flight(geometry=GEO, errors=ERRORS, seed=1, noise=INPUT_NOISE)
    ch = {k: v for k, v in flight.measured.items() if k not in ("vn", "ve", "vd")}

    def one() -> None:
        reconstruct(flight.t, ch, config=CompatibilityConfig(geometry=GEO))

    wall = median_time(one, repeat=7)
    cpu_s = _cpu(one)
    # Wall time on the shared machine is informational.
    ing = kinematic_flight(duration=60.0, rate=100.0, seed=7, errors={"az_bias": 0.1},
                           noise={"h": 0.0})  # fmt: skip
    ing_ch = {k: v[:6000] for k, v in ing.measured.items()}

    def ingest_one() -> None:
        res = reconstruct(ing.t[:6000], ing_ch, config=CompatibilityConfig())
        assert res.converged and res.verdict == "pass", (res.verdict, res.iterations)

    ing_s = _cpu(ingest_one)
    figs = [
        figure("reconstruct 60 s at 50 Hz, 19 parameters, CPU time", cpu_s, "s", None, "< 1 s",
               cpu_s < 1.0, wall_s=wall),
        figure("reconstruct the ingest benchmark's maneuver (60 s at 100 Hz, 22 parameters), "
               "CPU time", ing_s, "s", INGEST_MANEUVER_BEFORE_S, "< 1 s", ing_s < 1.0,
               baseline_is="the same maneuver before the speed-up (commit 06e5f29), "
               "measured then"),
    ]  # fmt: skip
    for input_noise in (False, True):
        for label, acc in _synthetic_runs(runs, input_noise).items():
            figs += _figures(label, acc, ERRORS)
    if sim_runs > 0:
        acc, truth = _sim_runs(sim_runs)
        figs += _figures("sim6dof", acc["sim6dof"], truth)
        figs.append(_sim_model_error(acc["sim6dof"]))
    # Only the default run writes results/compat.json; other run counts go to their own file.
    custom = args.runs is not None or args.sim_runs is not None
    name = "compat_quick" if args.quick else ("compat_custom" if custom else "compat")
    write_results(name, figs, runs=runs,
                  sim_runs=sim_runs, elapsed_s=time.perf_counter() - t_start)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
