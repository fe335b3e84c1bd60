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


PG_ADMIN = "postgresql://postgres@127.0.0.1:5432/postgres"
"""Default server of ``--pg`` (where throwaway databases may be created)."""

Figures = list[dict[str, Any]]


def run_group(
    name: str,
    figures: Callable[..., Figures | tuple[Figures, dict[str, Any]]],
    doc: str,
    *,
    pg: bool = False,
    scratch: str | None = None,
    quick_help: str = "smaller data, under a minute",
) -> Path:
    """Command line of a benchmark group: ``[--quick]``, then ``figures(quick)`` (a list of
    figures, or ``(figures, extra meta)``) written as NAME.json (NAME_quick.json) with the
    wall time and the load average.

    ``pg`` adds ``--pg URL`` (default ``$FTDB_BENCH_PG``, else :data:`PG_ADMIN`), passed as
    ``figures(quick, pg=URL)``; ``scratch`` makes a temporary folder of that prefix, passed
    as ``root=`` and removed afterwards (also on an error).
    """
    import argparse
    import os
    import shutil
    import tempfile

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=quick_help)
    if pg:
        ap.add_argument("--pg", default=os.environ.get("FTDB_BENCH_PG", PG_ADMIN),
                        help="PostgreSQL server URL for throwaway databases")  # fmt: skip
    args = ap.parse_args()
    quick, kw = args.quick, ({"pg": args.pg} if pg else {})
    t0 = time.perf_counter()
    root = Path(tempfile.mkdtemp(prefix=scratch)) if scratch is not None else None
    try:
        got = figures(quick, **kw, **({} if root is None else {"root": root}))
    finally:
        if root is not None:
            shutil.rmtree(root, ignore_errors=True)
    figs, extra = got if isinstance(got, tuple) else (got, {})
    return write_results(
        f"{name}_quick" if quick else name,
        figs,
        quick=quick,
        wall_time_s=time.perf_counter() - t0,
        load_average=os.getloadavg(),
        note="the machine's 2 cores are shared with other work; wall times include its load",
        **extra,
    )


def store_record(
    cat: Any,
    s: Any,
    aircraft: str,
    sortie: str,
    t: Any,
    ch: dict[str, Any],
    units: dict[str, str] | None = None,
    rate: float | None = None,
) -> Any:
    """A record of ``aircraft`` (flight ``sortie``) with one rate group: channels ``ch`` at
    times ``t`` [s] written to the store, the catalog rows added in session ``s``; returns the
    record (flushed). ``rate`` [Hz] defaults to 1 / (t[1] - t[0]), ``units`` (SI) to ""."""
    from ftdb.models import Channel, Record, RecordFile
    from ftdb.store import ChannelMeta, make_table, seconds_to_ns

    units = units or {}
    table = make_table(seconds_to_ns(t), ch, {n: ChannelMeta(unit=units.get(n, "")) for n in ch})
    stored = cat.store.write(table)
    del table
    fl = cat.get_or_create_flight(s, cat.aircraft(s, aircraft), sortie)
    rec = Record(flight_id=fl.id, source_name=f"{sortie}.parquet", format="parquet",
                 size_bytes=stored.size_bytes, sha256=stored.sha256,
                 duration=float(t[-1] - t[0]))  # fmt: skip
    f = RecordFile(group="fast", sample_rate=rate or 1.0 / float(t[1] - t[0]),
                   n_samples=len(t), t_first_ns=stored.t_first_ns, t_last_ns=stored.t_last_ns,
                   path=stored.path, sha256=stored.sha256,
                   size_bytes=stored.size_bytes)  # fmt: skip
    rec.files.append(f)
    s.add(rec)
    s.flush()
    for name, v in ch.items():
        s.add(Channel(record_id=rec.id, file_id=f.id, name=name, unit=units.get(name, ""),
                      n_samples=len(v)))  # fmt: skip
    s.flush()
    return rec


def sqlite_catalog(root: Any, aircraft: str, a: Any) -> Any:
    """A new SQLite catalog (store) under folder ``root`` with aircraft ``aircraft`` of the
    geometry, mass and inertias of ``a`` (``AircraftConstants``) and one configuration."""
    from ftdb.catalog import Catalog
    from ftdb.settings import load_settings

    cat = Catalog(load_settings(url=f"sqlite:///{(Path(root) / 'catalog.db').as_posix()}",
                                data=(Path(root) / "store").as_posix()))  # fmt: skip
    cat.init()
    cat.add_aircraft({
        "name": aircraft, "hq_class": "I",
        "geometry": {"s": a.s, "b": a.b, "cbar": a.cbar},
        "configurations": [{"name": "clean", "flaps_deg": 0.0, "gear": "up", "mass": a.mass,
                            "ix": a.ix, "iy": a.iy, "iz": a.iz, "ixz": a.ixz}],
    })  # fmt: skip
    return cat
