"""Monte Carlo benchmark of the drag-polar methods (direct and model-based).

Truth: the 6-DOF simulation (ftdb.sim, ftdb-jet clean, CD = CD0 + k CL^2) flying a roller
coaster, a windup turn and a slowdown at 6000 m / 180 m/s; each Monte Carlo run adds fresh
seeded white sensor noise (analysis.polar.simulate.SensorNoise defaults) and fits one polar
from the three maneuvers pooled. Scenarios: engine deck exact, deck 3 % high, deck 3 % low
(the analysis is told the deck's 1-sigma uncertainty is 3 %). Common random numbers: the same
noise realisations are used in every scenario.

Figures (medians over runs; ``baseline`` says what the value is compared with):
- ``<method> <param> median / truth`` (no thrust error): baseline = truth, target |ratio-1|
  <= 3 % for CD0, 5 % for k and e (the test done criteria);
- ``model <param> scatter / direct <param> scatter``: Monte Carlo standard deviation,
  baseline = the direct method's (robust MAD scatter and every run's values in ``summary``);
- ``<method> <param> reported SE / MC scatter``: calibration of the standard errors,
  baseline = Monte Carlo scatter, target 0.7..1.5;
- ``<method> |CD0 or e shift| for deck +/-3 % / propagated``: the actual change caused by a
  3 % deck error against the reported 1-sigma thrust effect (baseline); pooled maneuvers at
  different thrust levels move the thrust error largely into k (and e) rather than CD0;
- ``<method> CD0 median / truth, deck +/-3 %``: bias with a thrust error, target within
  the reported total uncertainty (informational; thrust error dominates).

Run: ``python benchmarks/polar.py [--quick] [--runs N] [--out PATH]`` (writes
results/polar.json; ``--quick``: results/polar_quick.json).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from analysis.polar import direct_polar  # noqa: E402
from analysis.polar.model_based import model_polar  # noqa: E402
from analysis.polar.simulate import (  # noqa: E402
    SIXDOF_KINDS,
    SensorNoise,
    add_noise,
    simulate_6dof_maneuver,
)

THRUST_SIGMA = 0.03
SCENARIOS = (0.0, +0.03, -0.03)  # deck error: table thrust = true / (1 + error)


def _robust_std(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def _figure(name: str, value: float, unit: str, baseline: float, target: str, met: bool) -> dict:
    ratio = value / baseline if baseline else float("nan")
    return {
        "name": name,
        "value": float(value),
        "unit": unit,
        "baseline": float(baseline),
        "ratio": float(ratio),
        "target": target,
        "met": bool(met),
    }


def run(runs: int, seed: int = 0) -> tuple[list[dict], dict]:
    sims = [simulate_6dof_maneuver(kind, rng=np.random.default_rng(seed)) for kind in SIXDOF_KINDS]
    truth = sims[0]
    e_true = 1.0 / (math.pi * truth.k * truth.aspect_ratio)
    geo = dict(s=truth.s, aspect_ratio=truth.aspect_ratio, tilt=truth.tilt)
    rng = np.random.default_rng(seed + 1)
    noise = SensorNoise()
    rows: dict[tuple[str, float], list[tuple[float, ...]]] = {}
    times = {"direct": [], "model": []}
    propagated: dict[str, dict[str, float]] = {}
    for i in range(runs):
        noisy = [add_noise(sm.clean, noise, rng) for sm in sims]
        for err in SCENARIOS:
            data = [dataclasses.replace(d, thrust=d.thrust / (1.0 + err)) for d in noisy]
            # Thrust propagation is evaluated once (first run, exact deck); it is a
            # deterministic function of the data and costs two refits.
            unc = THRUST_SIGMA if (i == 0 and err == 0.0) else 0.0
            for method, fn in (("direct", direct_polar), ("model", model_polar)):
                t0 = time.perf_counter()
                f = fn(data, thrust_uncertainty=unc, **geo).bands[0]
                times[method].append(time.perf_counter() - t0)
                rows.setdefault((method, err), []).append(
                    (f.cd0, f.k, f.e, f.cd0_se, f.k_se, f.e_se)
                )
                if unc:
                    propagated[method] = {"CD0": f.thrust_dcd0, "e": f.thrust_de}
    figures: list[dict] = []
    summary: dict[str, object] = {
        "runs": runs,
        "truth": {"cd0": truth.cd0, "k": truth.k, "e": e_true},
        "maneuvers": list(SIXDOF_KINDS),
        "aircraft": "ftdb-jet clean, 6000 m, 180 m/s",
        "thrust_sigma": THRUST_SIGMA,
    }
    scatter: dict[tuple[str, str], float] = {}
    robust: dict[str, float] = {}
    summary["per_run"] = {
        f"{m} deck {e:+.0%}": {"cd0": [x[0] for x in v], "k": [x[1] for x in v],
                               "e": [x[2] for x in v], "cd0_se": [x[3] for x in v]}
        for (m, e), v in rows.items()
    }  # fmt: skip
    summary["robust_scatter_mad"] = robust
    for method in ("direct", "model"):
        r = np.array(rows[(method, 0.0)])
        for j, (par, true, tol) in enumerate(
            (("CD0", truth.cd0, 0.03), ("k", truth.k, 0.05), ("e", e_true, 0.05))
        ):
            med = float(np.median(r[:, j]))
            figures.append(
                _figure(f"{method} {par} median / truth (exact deck)", med, "1", true,
                        f"|ratio-1| <= {tol:.2f}", abs(med / true - 1) <= tol)
            )  # fmt: skip
            sc = float(np.std(r[:, j], ddof=1))
            scatter[(method, par)] = sc
            robust[f"{method} {par}"] = _robust_std(r[:, j])
            se = float(np.median(r[:, 3 + j]))
            figures.append(
                _figure(f"{method} {par} reported SE / MC scatter", se, "1", sc,
                        "0.7 <= ratio <= 1.5", 0.7 <= se / sc <= 1.5 if sc > 0 else False)
            )  # fmt: skip
        for err in SCENARIOS[1:]:
            rb = np.array(rows[(method, err)])
            # The deck error is |err|/sigma thrust sigmas; the reported effect is per sigma.
            for j, par in ((0, "CD0"), (2, "e")):
                shift = abs(float(np.median(rb[:, j] - r[:, j])))
                expected = propagated[method][par] * abs(err) / THRUST_SIGMA
                slack = 0.2 * expected + 0.5 * float(np.median(r[:, 3 + j]))
                figures.append(
                    _figure(f"{method} |{par} shift| for deck {err:+.0%} / propagated thrust "
                            "effect", shift, "1", expected,
                            "|shift - propagated| <= 20 % of it + 0.5 statistical SE",
                            abs(shift - expected) <= slack)
                )  # fmt: skip
            med = float(np.median(rb[:, 0]))
            tot = math.hypot(float(np.median(rb[:, 3])), propagated[method]["CD0"])
            figures.append(
                _figure(f"{method} CD0 median / truth (deck {err:+.0%})", med, "1", truth.cd0,
                        "|value-truth| <= 2 x total 1-sigma (stat + thrust)",
                        abs(med - truth.cd0) <= 2 * tot)
            )  # fmt: skip
    for par in ("CD0", "k", "e"):
        a, b = scatter[("model", par)], scatter[("direct", par)]
        figures.append(
            _figure(f"model {par} scatter / direct {par} scatter", a, "1", b,
                    "ratio <= 1.5 (model-based as precise as direct)", a / b <= 1.5)
        )  # fmt: skip
    for method in ("direct", "model"):
        t_med = float(np.median(times[method]))
        figures.append(
            _figure(f"{method} fit time (3 maneuvers pooled), median", t_med, "s", 10.0,
                    "<= 10 s", t_med <= 10.0)
        )  # fmt: skip
    summary["propagated_thrust_dcd0"] = propagated
    return figures, summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few runs (under a minute)")
    parser.add_argument("--runs", type=int, default=None, help="Monte Carlo runs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None,
                        help="result file (default results/polar.json; --quick: "
                             "results/polar_quick.json)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.out is None:
        name = "polar_quick.json" if args.quick else "polar.json"
        args.out = Path(__file__).parent / "results" / name
    runs = args.runs or (4 if args.quick else 40)
    t0 = time.perf_counter()
    figures, summary = run(runs, seed=args.seed)
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["quick"] = bool(args.quick)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"figures": figures, "summary": summary}, indent=2) + "\n")
    for f in figures:
        mark = "ok " if f["met"] else "NO "
        print(f"{mark} {f['name']}: {f['value']:.5g} {f['unit']} (baseline {f['baseline']:.5g},"
              f" ratio {f['ratio']:.3f}; target {f['target']})")  # fmt: skip
    print(f"{runs} runs in {summary['wall_time_s']:.1f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
