"""Ingest benchmark: `ftdb ingest` against the floor (pyarrow read + Parquet write) and the
naive peer (pandas read_csv + DataFrame.to_sql into SQLite), same data, same machine, same run.

Data (generated under benchmarks/data/, git-ignored): a flight of 200 channels at 100 Hz plus 20
at 10 Hz (blank between their samples), 1 hour (``--quick``: 9 minutes, 76 MB: still above the
reader's 64-MB load limit, so both files stream as the full-size ones do), as CSV (header row,
units row) and Parquet; plus a 4-hour CSV (``--quick``: 36 minutes) for memory scaling. The
kinematic channels come from a known-truth synthetic maneuver (ingest.compatibility.synthetic),
tiled, so that compatibility can run on 10 maneuvers (``--quick``: 9; ingest's chunks scaled down to
8,192 rows).

Every measurement runs in its own subprocess, started by a small launcher (``LAUNCH``); wall
time from a monotonic clock, CPU time (user + system, all threads) and peak RSS from the
launcher's rusage of it (forked from the benchmark itself, a child's peak RSS would start at the
benchmark's, which holds the generated data). ``ftdb
ingest`` runs as it does by default (quality checks, derived channels, segmentation) except for
the compatibility figure, which adds ``compat=on`` and leaves segmentation off so that
compatibility runs on exactly the sidecar's maneuvers. The floor and ingest runs alternate (a
load change on a shared machine hits both). Medians over ``--runs`` runs (the naive peer: fewer
runs in full mode, it is slow). Writes benchmarks/results/ingest.json:
``{"figures": [{"name", "value", "unit", "baseline", "ratio", "target", "met"}], ...}``.

Usage: python benchmarks/ingest.py [--quick] [--runs N] [--keep] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DATA = HERE / "data"
RESULTS = HERE / "results" / "ingest.json"

FAST_RATE = 100.0
SLOW_RATE = 10.0
N_FAST = 200
N_SLOW = 20
TILE_S = 60.0  # one synthetic maneuver, repeated
N_MANEUVERS = 10
QUICK_CHUNK_ROWS = 8192  # ingest's 65,536-row chunk scaled by the quick data's 0.15

KIN = {  # canonical -> (source name, unit, factor from SI to the source unit)
    "alpha_vane": ("AOA", "deg", 180 / math.pi),
    "beta_vane": ("AOS", "deg", 180 / math.pi),
    "p": ("P", "deg/s", 180 / math.pi),
    "q": ("Q", "deg/s", 180 / math.pi),
    "r": ("R", "deg/s", 180 / math.pi),
    "ax": ("AX", "g", 1 / 9.80665),
    "ay": ("AY", "g", 1 / 9.80665),
    "az": ("AZ", "g", 1 / 9.80665),
    "phi": ("PHI", "deg", 180 / math.pi),
    "theta": ("THETA", "deg", 180 / math.pi),
    "psi": ("PSI", "deg", 180 / math.pi),
    "vn": ("VN", "m/s", 1.0),
    "ve": ("VE", "m/s", 1.0),
    "vd": ("VD", "m/s", 1.0),
}

PROFILE = """
name = "bench"
version = "1"
description = "ingest benchmark: 200 channels at 100 Hz, 20 at 10 Hz"
[time]
channel = "TIME"
format = "s"
[channels]
PS = { to = "ps", unit = "hPa" }
QC = { to = "qc", unit = "hPa" }
TT = { to = "tt", unit = "degC" }
DE = { to = "de", unit = "deg" }
DA = { to = "da", unit = "deg" }
DR = { to = "dr", unit = "deg" }
""" + "".join(f'{src} = {{ to = "{c}", unit = "{u}" }}\n' for c, (src, u, _f) in KIN.items())


# ------------------------------------------------------------------------------ data


def _tile() -> dict[str, np.ndarray]:
    """One 60 s maneuver at 100 Hz in source units (the kinematic channels and air data)."""
    sys.path.insert(0, str(REPO))
    from ftdb import atmosphere as isa
    from ingest.compatibility.synthetic import kinematic_flight

    fl = kinematic_flight(duration=TILE_S, rate=FAST_RATE, seed=7, errors={"az_bias": 0.1})
    n = int(TILE_S * FAST_RATE)
    m = {k: v[:n] for k, v in fl.measured.items()}
    h = fl.true["h"][:n]
    vtas = fl.true["vtas"][:n]
    ts = isa.temperature(h)
    ps = isa.pressure(h)
    mach = vtas / isa.speed_of_sound(ts)
    out = {src: m[c] * f for c, (src, _u, f) in KIN.items()}
    out["PS"] = ps / 100.0
    out["QC"] = isa.impact_pressure(mach, ps) / 100.0
    out["TT"] = isa.total_temperature(ts, mach) - 273.15
    t = np.arange(n) / FAST_RATE
    out["DE"] = 1.5 * np.sin(2 * np.pi * 0.4 * t)
    out["DA"] = 2.0 * np.sin(2 * np.pi * 0.25 * t)
    out["DR"] = 1.0 * np.sin(2 * np.pi * 0.15 * t)
    return out


def _columns() -> tuple[list[str], list[str]]:
    """(fast channel names, slow channel names), in file order after TIME."""
    tile_names = [*(v[0] for v in KIN.values()), "PS", "QC", "DE", "DA", "DR"]
    fast = tile_names + [f"CH{i:03d}" for i in range(N_FAST - len(tile_names))]
    slow = ["TT"] + [f"SLOW{i:02d}" for i in range(N_SLOW - 1)]
    return fast, slow


def _units(names: list[str]) -> list[str]:
    by = {src: u for src, u, _f in KIN.values()}
    by |= {"PS": "hPa", "QC": "hPa", "TT": "degC", "DE": "deg", "DA": "deg", "DR": "deg"}
    return ["s"] + [by.get(n, "V") for n in names]


def _block(t0_s: float, n: int, tile: dict[str, np.ndarray], rng: np.random.Generator):
    """n rows from time t0_s: (time, {name: values}), NaN for slow channels between samples."""
    fast, slow = _columns()
    i0 = int(round(t0_s * FAST_RATE))
    rows = np.arange(i0, i0 + n)
    tile_n = next(iter(tile.values())).size
    k = rows % tile_n
    cols: dict[str, np.ndarray] = {}
    base = np.sin(2 * np.pi * rows / 6000.0)
    for j, name in enumerate(fast):
        if name in tile:
            cols[name] = np.round(tile[name][k], 6)
        else:
            cols[name] = np.round(5.0 + base * (1 + j % 7) + 0.01 * rng.standard_normal(n), 4)
    slow_rows = rows % int(FAST_RATE / SLOW_RATE) == 0
    for j, name in enumerate(slow):
        v = np.full(n, np.nan)
        src = tile[name][k] if name in tile else 20.0 + base * (1 + j % 3)
        v[slow_rows] = np.round(np.asarray(src)[slow_rows], 4)
        cols[name] = v
    return rows / FAST_RATE, cols


def generate(hours: float, csv_path: Path, parquet_path: Path | None) -> None:
    """Write the CSV (and Parquet) flight of ``hours`` in 10-minute blocks (bounded memory)."""
    import pyarrow as pa
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    tile = _tile()
    rng = np.random.default_rng(1)
    fast, slow = _columns()
    names = fast + slow
    units = _units(names)
    n_total = int(round(hours * 3600 * FAST_RATE))
    block = int(600 * FAST_RATE)
    tmp_csv = csv_path.with_suffix(".partial")
    pq_writer = None
    with open(tmp_csv, "wb") as fh:
        fh.write((",".join(["TIME", *names]) + "\n").encode())
        fh.write((",".join(units) + "\n").encode())
        for start in range(0, n_total, block):
            n = min(block, n_total - start)
            t, cols = _block(start / FAST_RATE, n, tile, rng)
            arrays = [pa.array(np.round(t, 2))] + [
                pa.array(cols[c], from_pandas=True) for c in names
            ]
            table = pa.Table.from_arrays(arrays, names=["TIME", *names])
            pcsv.write_csv(table, fh, pcsv.WriteOptions(include_header=False))
            if parquet_path is not None:
                ptable = pa.Table.from_arrays(
                    [pa.array(np.round(t, 2))] + [pa.array(cols[c]) for c in names],
                    schema=pa.schema(
                        [pa.field("TIME", pa.float64(), metadata={"unit": "s"})]
                        + [
                            pa.field(c, pa.float64(), metadata={"unit": u})
                            for c, u in zip(names, units[1:], strict=True)
                        ]
                    ),
                )
                if pq_writer is None:
                    pq_writer = pq.ParquetWriter(str(parquet_path) + ".partial", ptable.schema)
                pq_writer.write_table(ptable, row_group_size=65_536)
    tmp_csv.rename(csv_path)
    if pq_writer is not None:
        pq_writer.close()
        Path(str(parquet_path) + ".partial").rename(parquet_path)


def sidecar(csv: Path, n: int = N_MANEUVERS) -> None:
    """``n`` maneuvers (the first n tiles) for compatibility."""
    mans = [
        {"t_start": i * TILE_S, "t_end": (i + 1) * TILE_S - 0.01, "type": "multisine"}
        for i in range(n)
    ]
    csv.with_name(csv.stem + ".flight.json").write_text(json.dumps({"maneuvers": mans}))


# ------------------------------------------------------------------------- measuring

FLOOR = r"""
import sys, pyarrow as pa, pyarrow.csv as pcsv, pyarrow.parquet as pq
src, out = sys.argv[1], sys.argv[2]
if src.endswith(".csv"):
    table = pcsv.read_csv(src, read_options=pcsv.ReadOptions(skip_rows_after_names=1))
else:
    table = pq.read_table(src)
floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
pq.write_table(table, out, compression="zstd", use_dictionary=False,
               column_encoding=dict.fromkeys(floats, "BYTE_STREAM_SPLIT"))
"""

NAIVE = r"""
import sys, sqlite3, pandas as pd
src, out = sys.argv[1], sys.argv[2]
df = pd.read_csv(src, skiprows=[1])
con = sqlite3.connect(out)
df.to_sql("samples", con, index=False, chunksize=10_000)
con.close()
"""


# Runs the command and reports its wall time, peak RSS and CPU time on stderr's last line. A
# child's ru_maxrss starts at the RSS of the process it was forked from (Linux keeps the
# high-water mark over fork and exec), so the measured command must be forked from this small
# process, not from the benchmark, whose RSS holds the generated data.
LAUNCH = r"""
import resource, subprocess, sys, time
t0 = time.perf_counter()
code = subprocess.call(sys.argv[1:])
wall = time.perf_counter() - t0
u = resource.getrusage(resource.RUSAGE_CHILDREN)
sys.stderr.write(f"\n@measure {wall!r} {u.ru_maxrss} {u.ru_utime + u.ru_stime!r}\n")
sys.exit(code)
"""


def measure(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, float]:
    """Wall time [s], peak RSS [MB] and CPU time (user + system) [s] of one subprocess, run
    from a small launcher (``LAUNCH``) so that its peak RSS is its own."""
    proc = subprocess.Popen([sys.executable, "-c", LAUNCH, *cmd], env=env, cwd=DATA,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    out_b, err_b = proc.communicate()
    out, err = out_b.decode(), err_b.decode()
    head, _, last = err.rstrip().rpartition("\n")
    if proc.returncode != 0 or not last.startswith("@measure "):
        raise RuntimeError(f"{' '.join(cmd[:4])} failed ({proc.returncode}): {err[-2000:]}")
    if "--json" in cmd:
        res = json.loads(out)
        if res["failed"] or not res["ingested"]:
            raise RuntimeError(f"ingest did not ingest: {out[-2000:]}")
    wall, rss_kb, cpu = (float(x) for x in last.split()[1:])
    return wall, rss_kb / 1024.0, cpu  # Linux: ru_maxrss in kB


def ftdb_cmd(path: Path, *extra: str) -> list[str]:
    """``ftdb ingest`` of ``path`` with the benchmark profile (default steps; ``extra`` adds)."""
    code = "import sys; from app.cli import main; main(sys.argv[1:])"
    return [sys.executable, "-c", code, "ingest", str(path), "--profile", str(DATA / "bench.toml"),
            "--force", "--json", *extra]  # fmt: skip


def ftdb_env() -> dict[str, str]:
    cat = DATA / "catalog"
    env = {k: v for k, v in os.environ.items() if k != "FTDB_CONFIG"}
    return {
        **env,
        "PYTHONPATH": str(REPO),
        "FTDB_URL": f"sqlite:///{(cat / 'catalog.db').as_posix()}",
        "FTDB_DATA": (cat / "store").as_posix(),
    }


def reset_catalog() -> None:
    cat = DATA / "catalog"
    shutil.rmtree(cat, ignore_errors=True)
    cat.mkdir(parents=True)
    env = ftdb_env()
    code = "from app.cli import main; main(['init'])"
    subprocess.run([sys.executable, "-c", code], env=env, cwd=DATA, check=True, capture_output=True)


def median_of(runs: int, fn) -> tuple[float, float, list[float], float]:
    """(median wall [s], max peak RSS [MB], walls, median CPU [s]) of ``runs`` runs."""
    return summary([fn() for _ in range(runs)])


def summary(samples: list[tuple[float, float, float]]) -> tuple[float, float, list[float], float]:
    walls = [s[0] for s in samples]
    return (
        statistics.median(walls),
        max(s[1] for s in samples),
        walls,
        statistics.median(s[2] for s in samples),
    )


def alternating(runs: int, fns: dict[str, object]) -> dict[str, tuple]:
    """Run each of ``fns`` once per repetition, in turn; the summary of each."""
    samples: dict[str, list] = {k: [] for k in fns}
    for _ in range(runs):
        for k, fn in fns.items():
            samples[k].append(fn())
    return {k: summary(v) for k, v in samples.items()}


def figure(name, value, unit, baseline=None, target=None, met=None, ratio=None, **extra):
    if ratio is None and baseline:
        ratio = value / baseline
    return {
        "name": name,
        "value": round(value, 4),
        "unit": unit,
        "baseline": None if baseline is None else round(baseline, 4),
        "ratio": None if ratio is None else round(ratio, 4),
        "target": target,
        "met": met,
        **extra,
    }


def _load() -> float:
    """1-minute load average (NaN where unknown): the machine is shared, wall times vary."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="9-minute flight, one run each")
    ap.add_argument("--runs", type=int, default=None, help="runs per measurement (median)")
    ap.add_argument("--keep", action="store_true", help="keep generated data between runs")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="result file (default results/ingest.json; --quick: results/ingest_quick.json)",
    )
    args = ap.parse_args()
    out_path = args.out or (RESULTS.with_name("ingest_quick.json") if args.quick else RESULTS)
    hours = 0.15 if args.quick else 1.0
    runs = args.runs or (1 if args.quick else 3)
    naive_runs = runs if args.quick else 1
    n_man = min(N_MANEUVERS, int(hours * 3600 / TILE_S))
    DATA.mkdir(parents=True, exist_ok=True)
    (DATA / "bench.toml").write_text(PROFILE)
    tag = "quick" if args.quick else "full"
    csv1 = DATA / f"flight_{tag}_1x.csv"
    pq1 = DATA / f"flight_{tag}_1x.parquet"
    csv4 = DATA / f"flight_{tag}_4x.csv"
    t0 = time.perf_counter()
    load0 = _load()
    if not (args.keep and csv1.exists() and pq1.exists()):
        generate(hours, csv1, pq1)
    if not (args.keep and csv4.exists()):
        generate(4 * hours, csv4, None)
    gen_s = time.perf_counter() - t0
    compat_csv = DATA / f"flight_{tag}_compat.csv"
    if not compat_csv.exists():
        os.link(csv1, compat_csv) if hasattr(os, "link") else shutil.copy(csv1, compat_csv)
    sidecar(compat_csv, n_man)
    env = ftdb_env()
    reset_catalog()
    out_pq = DATA / "floor_out.parquet"
    out_db = DATA / "naive.db"

    def floor(src: Path):
        return lambda: measure([sys.executable, "-c", FLOOR, str(src), str(out_pq)])

    def naive(src: Path):
        def run():
            out_db.unlink(missing_ok=True)
            return measure([sys.executable, "-c", NAIVE, str(src), str(out_db)])

        return run

    # quick: chunks scaled down with the data, so that the short file also streams in many
    # chunks and the 4x/1x memory ratio compares steady states as the full-size run does
    scaled = ("--config", f"chunk_rows={QUICK_CHUNK_ROWS}") if args.quick else ()

    def ingest(src: Path, *extra: str):
        return lambda: measure(ftdb_cmd(src, *scaled, *extra), env)

    res = {}
    res |= alternating(runs, {"floor_csv": floor(csv1), "ingest_csv": ingest(csv1)})
    res |= alternating(runs, {"floor_parquet": floor(pq1), "ingest_parquet": ingest(pq1)})
    res["ingest_csv_compat"] = median_of(
        max(1, runs - 1),
        ingest(compat_csv, "--config", "compat=on", "--config", "segment=off"),
    )
    res["ingest_csv_4x"] = median_of(1 if not args.quick else runs, ingest(csv4))
    res["naive_csv"] = median_of(naive_runs, naive(csv1))
    figures = []
    for fmt in ("csv", "parquet"):
        w, r, _, c = res[f"ingest_{fmt}"]
        fw, fr, _, fc = res[f"floor_{fmt}"]
        figures.append(
            figure(
                f"ingest_{fmt}_wall_vs_floor",
                w,
                "s",
                fw,
                "ratio <= 1.5",
                w / fw <= 1.5,
                peak_rss_mb=round(r, 1),
                floor_peak_rss_mb=round(fr, 1),
                cpu_s=round(c, 3),
                floor_cpu_s=round(fc, 3),
                cpu_ratio=round(c / fc, 4),
            )
        )
    w, _r, _, _c = res["ingest_csv"]
    nw, nr, _, _nc = res["naive_csv"]
    fw = res["floor_csv"][0]
    figures.append(
        figure(
            "ingest_csv_speedup_vs_naive",
            nw / w,
            "x",
            nw / fw,
            ">= 10",
            nw / w >= 10,
            ingest_wall_s=round(w, 3),
            naive_wall_s=round(nw, 3),
            naive_peak_rss_mb=round(nr, 1),
            baseline_is="the floor's speed-up over the naive peer (same run): the most any "
            "ingest that parses the CSV can reach",
        )
    )
    figures.append(
        figure(
            "floor_csv_speedup_vs_naive",
            nw / fw,
            "x",
            None,
            None,
            None,
            floor_wall_s=round(fw, 3),
            naive_wall_s=round(nw, 3),
            note="how far the floor itself is from the naive peer: a bound on the speed-up "
            "any ingest that parses the CSV can reach; no target",
        )
    )
    cw, cr, _, _ = res["ingest_csv_compat"]
    figures.append(
        figure(
            f"ingest_csv_compat_{n_man}_maneuvers_wall",
            cw,
            "s",
            res["floor_csv"][0],
            None,
            None,
            peak_rss_mb=round(cr, 1),
            note=f"compatibility on for {n_man} maneuvers of {TILE_S:g} s; no target",
        )
    )
    r1 = res["ingest_csv"][1]
    figures.append(
        figure(
            "ingest_csv_peak_rss",
            r1,
            "MB",
            res["floor_csv"][1],
            "<= 1536",
            r1 <= 1536,
            baseline_is="the floor's peak RSS (pyarrow read + write, same file, same run)",
        )
    )
    r4 = res["ingest_csv_4x"][1]
    figures.append(
        figure(
            "ingest_csv_4x_peak_rss_vs_1x",
            r4,
            "MB",
            r1,
            "ratio <= 1.3",
            r4 / r1 <= 1.3,
            wall_s=round(res["ingest_csv_4x"][0], 3),
        )
    )
    out = {
        "benchmark": "ingest",
        "mode": tag,
        "hours": hours,
        "channels": {
            "fast": N_FAST,
            "fast_rate_hz": FAST_RATE,
            "slow": N_SLOW,
            "slow_rate_hz": SLOW_RATE,
        },  # fmt: skip
        "files_mb": {
            p.name: round(p.stat().st_size / 2**20, 1) for p in (csv1, pq1, csv4) if p.exists()
        },
        "runs": runs,
        "naive_runs": naive_runs,
        "generate_s": round(gen_s, 1),
        "elapsed_s": round(time.perf_counter() - t0, 1),
        "walls_s": {k: [round(x, 3) for x in v[2]] for k, v in res.items()},
        "cpu_s_median": {k: round(v[3], 3) for k, v in res.items()},
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_avg_1min_start_end": [round(load0, 2), round(_load(), 2)],
        },
        "figures": figures,
    }
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(out, indent=2) + "\n")
    for f in figures:
        print(f"{f['name']:45s} {f['value']:>10} {f['unit']:3s} ratio={f['ratio']} "
              f"target={f['target']} met={f['met']}")  # fmt: skip
    if not args.keep:
        out_pq.unlink(missing_ok=True)
        out_db.unlink(missing_ok=True)


if __name__ == "__main__":
    main()
