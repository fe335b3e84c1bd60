"""Shared benchmark helpers: timing medians and the results file format."""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"


def median_time(fn: Callable[[], Any], repeat: int = 15, warmup: int = 2) -> float:
    """Median wall time [s] of ``fn`` over ``repeat`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def figure(
    name: str,
    value: float,
    unit: str,
    baseline: float | None,
    target: str,
    met: bool,
    **extra: Any,
) -> dict[str, Any]:
    """One figure of a results file: value beside its baseline, their ratio, target, met."""
    ratio = None if baseline in (None, 0) else value / baseline
    return {
        "name": name,
        "value": value,
        "unit": unit,
        "baseline": baseline,
        "ratio": ratio,
        "target": target,
        "met": bool(met),
        **extra,
    }


def write_results(name: str, figures: list[dict[str, Any]], **meta: Any) -> Path:
    """Write benchmarks/results/NAME.json and print a one-line summary per figure."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps({"figures": figures, **meta}, indent=2) + "\n")
    for f in figures:
        base = "" if f["baseline"] is None else f" (baseline {f['baseline']:.4g})"
        print(
            f"{'ok ' if f['met'] else 'MISS'} {f['name']}: {f['value']:.4g} {f['unit']}{base}"
            f" target {f['target']}"
        )
    return path


def run_group(name: str, figures: Callable[[bool], list[dict[str, Any]]], doc: str) -> Path:
    """Command line of a benchmark group: ``[--quick]``, then its figures written as
    NAME.json (NAME_quick.json) with the wall time and the load average."""
    import argparse
    import os

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller data, under a minute")
    quick = ap.parse_args().quick
    t0 = time.perf_counter()
    figs = figures(quick)
    return write_results(
        f"{name}_quick" if quick else name,
        figs,
        quick=quick,
        wall_time_s=time.perf_counter() - t0,
        load_average=os.getloadavg(),
        note="the machine's 2 cores are shared with other work; wall times include its load",
    )
