"""Benchmark of the speed of output error on a longitudinal case and of the whole
``ftdb analyze derivatives`` command around it.

Case: the built-in ``longitudinal`` model (states V, alpha, theta, q; outputs vtas alpha theta q
ax az) with 11 free parameters (CL0 CLa CLde CD0 CDa Cm0 Cma Cmq Cmde and the ax, az biases),
a 60-s maneuver at 10 Hz (elevator 3211 then a long doublet for the phugoid, constant thrust
at the trim drag) simulated with ``analysis.estimation.simulation.simulate`` plus white noise
and accelerometer biases.

(a) output error CPU time in process (``time.process_time`` around ``output_error``), median
    of N repeats; target <= 0.5 s; baseline scipy.optimize.least_squares (2-point FD Jacobian)
    on the same unknowns and weights (``benchmarks.estimation._scipy_baseline``);
(b) the command: the maneuver in a throwaway SQLite catalog, ``ftdb analyze derivatives -m ID
    --model longitudinal --biases ax,az`` as a subprocess, its CPU time (user + sys from
    ``os.wait4``) over the in-run CPU time of the same job (``run_derivatives`` in this process,
    imports done, ``time.process_time``), medians; target ratio <= 3. The baseline of the
    command is the interpreter start-up (``python -c pass``).

    python benchmarks/estimation_speed.py [--quick]

writes benchmarks/results/estimation_speed.json (quick: estimation_speed_quick.json).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import json  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from analysis.estimation import Maneuver, get_model, output_error  # noqa: E402
from analysis.estimation.simulation import simulate  # noqa: E402
from analysis.estimation.synthetic import AIRCRAFT, multistep  # noqa: E402
from benchmarks._common import figure, run_group, sqlite_catalog, store_record  # noqa: E402
from benchmarks.estimation import _scipy_baseline  # noqa: E402

DURATION_S, RATE_HZ = 60.0, 10.0
V0, RHO = 53.0, 1.1
TRUTH = {"CL0": 0.30, "CLa": 4.60, "CLde": 0.36, "CD0": 0.03, "CDa": 0.25, "Cm0": 0.05,
         "Cma": -0.70, "Cmq": -12.0, "Cmde": -1.10}  # fmt: skip
NOISE = {"vtas": 0.1, "alpha": np.radians(0.1), "theta": np.radians(0.1), "q": np.radians(0.2),
         "ax": 0.05, "az": 0.05}  # fmt: skip
BIAS = {"ax": 0.05, "az": 0.1}
UNITS = {"vtas": "m/s", "alpha": "rad", "theta": "rad", "q": "rad/s", "ax": "m/s^2",
         "az": "m/s^2", "de": "rad", "qbar": "Pa", "thrust": "N"}  # fmt: skip
# the console script beside this interpreter (as a user runs it), else its entry point
_SCRIPT = Path(sys.executable).with_name("ftdb")
_ENTRY = [sys.executable, "-c", "from app.cli import main; main()"]
FTDB = [str(_SCRIPT)] if _SCRIPT.exists() else _ENTRY
CMD_ARGS = ("--model", "longitudinal", "--biases", "ax,az", "--json")


def longitudinal_case(seed: int = 0):
    """(maneuver, model, truth): the 60-s 10-Hz longitudinal maneuver from trim in level flight
    (trim alpha, elevator and thrust solved from the truth), noise and ax, az biases."""
    model = get_model("longitudinal")
    a, qbar = AIRCRAFT, 0.5 * RHO * V0**2
    w = a.mass * (a.g or 9.80665)
    mat = np.array([[TRUTH["CLa"], TRUTH["CLde"]], [TRUTH["Cma"], TRUTH["Cmde"]]])
    alpha0, de0 = np.linalg.solve(mat, [w / (qbar * a.s) - TRUTH["CL0"], -TRUTH["Cm0"]])
    # level trim with the thrust line on the body x axis: lift plus T sin(alpha) = weight is
    # met to O(alpha T / W) < 1 %, the rest is a slow climb or descent the fit models
    thrust = qbar * a.s * (TRUTH["CD0"] + TRUTH["CDa"] * alpha0) / np.cos(alpha0)
    t = np.arange(0.0, DURATION_S + 0.5 / RATE_HZ, 1.0 / RATE_HZ)
    de = de0 + multistep(t, 2.0, 0.7, np.radians(2.0))
    de += multistep(t, 15.0, 5.0, np.radians(1.0), (1, -1))  # phugoid: a 10-s doublet
    n = t.size
    sig = {"de": de, "qbar": np.full(n, qbar), "vtas": np.full(n, V0), "thrust": np.full(n, thrust)}
    x0 = [V0, alpha0, alpha0, 0.0]
    xs, ys = simulate(model, Maneuver(t, sig, "trim"), AIRCRAFT, values=TRUTH, x0=x0)
    rng = np.random.default_rng(seed)
    out = dict(sig)
    for j, o in enumerate(model.outputs):
        out[o] = ys[:, j] + BIAS.get(o, 0.0) + NOISE[o] * rng.standard_normal(n)
    out["qbar"] = 0.5 * RHO * out["vtas"] ** 2  # measured: density 2 qbar / V^2 = RHO
    return Maneuver(t, out, "long60"), model, dict(TRUTH)


def _cpu(fn) -> tuple[float, object]:
    c0 = time.process_time()
    res = fn()
    return time.process_time() - c0, res


def estimator_figures(repeat: int) -> list[dict]:
    man, model, truth = longitudinal_case()
    bias = tuple(BIAS)
    cpu, iters = [], []
    res = None
    for _ in range(repeat):
        c, res = _cpu(lambda: output_error(model, man, AIRCRAFT, bias_free=bias))
        cpu.append(c)
        iters.append(res.iterations)
    n_base = max(1, repeat // 3)
    base = [_cpu(lambda: _scipy_baseline(model, [man], bias))[0] for _ in range(n_base)]
    t_ours, t_base = statistics.median(cpu), statistics.median(base)
    err = {k: abs(res.estimates[k] - v) / res.std_errors[k] for k, v in truth.items()}
    free = [p.name for p in model.parameters if p.status == "free"] + [f"bias {b}" for b in bias]
    n_free = len(free)
    if n_free != 11:
        raise RuntimeError(f"the case has {n_free} free parameters, not 11: {free}")
    return [
        figure("output error CPU, longitudinal 60 s 10 Hz, 11 parameters", t_ours, "s", t_base,
               "<= 0.5 s", t_ours <= 0.5, repeats=repeat, cpu_s=cpu,
               iterations=statistics.median(iters), n_free=n_free, free=free,
               initial_states_estimated=len(model.state_channels),
               max_error_in_std_errors=max(err.values()),
               baseline_method="scipy.optimize.least_squares trf, 2-point jac (CPU)")
    ]  # fmt: skip


def build_catalog(root: Path, man: Maneuver):
    """A SQLite catalog under ``root`` with the AIRCRAFT and ``man`` as one pitch maneuver of
    one record; returns (catalog, maneuver id)."""
    from ftdb.maneuvers import ManeuverSpec, add_maneuvers

    cat = sqlite_catalog(root, "bench-long", AIRCRAFT)
    cols = {k: np.asarray(man[k], float) for k in UNITS}
    with cat.session() as s:
        rec = store_record(cat, s, "bench-long", "L1", man.t, cols, UNITS, RATE_HZ)
        ac = cat.aircraft(s, "bench-long")
        spec = ManeuverSpec(t_start=0.0, t_end=float(man.t[-1]), type="short_period",
                            configuration_id=ac.configurations[0].id)  # fmt: skip
        (m,) = add_maneuvers(s, rec, [spec])
        s.flush()
        return cat, m.id


def _child_cpu(args: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """(user + sys CPU [s], wall [s], stdout) of a child process (``RUSAGE_CHILDREN``
    before and after it)."""
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    p = subprocess.run(args, env=env, capture_output=True, text=True, check=False)
    wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode:
        raise RuntimeError(f"{' '.join(args[1:])} exited {p.returncode}: {p.stderr[-400:]}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return cpu, wall, p.stdout


def command_figures(repeat: int) -> list[dict]:
    from analysis.jobs.derivatives import run_derivatives
    from ftdb.runs import run_summary

    man, _, _ = longitudinal_case()
    with tempfile.TemporaryDirectory(prefix="ftdb-speed-bench-") as tmp:
        cat, mid = build_catalog(Path(tmp), man)
        env = {**os.environ, "FTDB_URL": cat.settings.url,
               "FTDB_DATA": cat.settings.data}  # fmt: skip
        job = {"model": "longitudinal", "bias_free": ("ax", "az")}
        run_derivatives(cat, [mid], **job)  # warm-up: imports and caches of this process
        in_run, cmd_cpu, cmd_wall, durations, start_cpu = [], [], [], [], []
        for _ in range(repeat):
            in_run.append(_cpu(lambda: run_derivatives(cat, [mid], **job))[0])
            c, w, out = _child_cpu([*FTDB, "analyze", "derivatives", "-m", str(mid), *CMD_ARGS],
                                   env)  # fmt: skip
            cmd_cpu.append(c)
            cmd_wall.append(w)
            run = run_summary(cat, int(json.loads(out)["run_id"]))
            if run["status"] not in ("done", "warn"):
                raise RuntimeError(f"run {run['id']} {run['status']}: {run['error']}")
            durations.append(run["duration_s"])
            start_cpu.append(_child_cpu([sys.executable, "-c", "pass"], env)[0])
    t_in, t_cmd = statistics.median(in_run), statistics.median(cmd_cpu)
    ratio = t_cmd / t_in
    return [
        figure("ftdb analyze derivatives CPU, longitudinal 60 s 10 Hz", t_cmd, "s",
               statistics.median(start_cpu), "-", True, wall_s=statistics.median(cmd_wall),
               run_duration_s=statistics.median(durations), repeats=repeat,
               baseline_method="python -c pass (interpreter start-up CPU)"),
        figure("ftdb analyze derivatives CPU / in-run job CPU", ratio, "x", 1.0, "<= 3",
               ratio <= 3.0, command_cpu_s=cmd_cpu, in_run_cpu_s=in_run, repeats=repeat),
    ]  # fmt: skip


def figures(quick: bool) -> list[dict]:
    """Section (a) then (b); quick: 3 repeats each, else 9 and 7."""
    return estimator_figures(3 if quick else 9) + command_figures(3 if quick else 7)


if __name__ == "__main__":
    run_group("estimation_speed", figures, __doc__)
