"""Store benchmark: what verified reads cost beside unverified ones, on a folder and on S3.

One record file of 20 float channels at 100 Hz (1 h; ``--quick``: 10 min) is written to a
local folder and to a bucket on a local S3 server (moto in server mode, 127.0.0.1). Figures,
each beside a baseline measured in the same run (medians):

- the first read of a 60 s window by a process, verified (every byte hashed: the per-process
  cache cleared before each read) against the same read unverified; target: the extra time is
  at most 1.25 x the time to hash the file's bytes in memory (folder);
- a repeated read of that window, verified (cached by file signature) against unverified;
  target ratio <= 1.2 (folder) and <= 1.5 (S3: one HEAD request more per read);
- `ftdb store verify --all`'s rate over the file [MB/s] against hashing the same bytes in
  memory; target >= 0.5 of it.

    python benchmarks/store.py [--quick]

Results: benchmarks/results/store.json (``--quick``: store_quick.json).
"""

from __future__ import annotations

import hashlib
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import figure, median_time, run_group  # noqa: E402
from ftdb.store import TimeHistoryStore, make_table, seconds_to_ns  # noqa: E402
from ftdb.store_integrity import VERIFIED  # noqa: E402

RATE = 100.0
N_CHANNELS = 20
WINDOW_S = 60.0


def _write(store: TimeHistoryStore, duration: float) -> tuple[str, int]:
    n = int(duration * RATE)
    rng = np.random.default_rng(0)
    t = np.arange(n) / RATE
    cols = {f"c{i}": np.cumsum(rng.normal(size=n)) * 1e-3 + np.sin(t * 0.01 * (i + 1))
            for i in range(N_CHANNELS)}  # fmt: skip
    f = store.write(make_table(seconds_to_ns(t), cols))
    return f.path, f.size_bytes


def _timed(fn) -> float:  # noqa: ANN001
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _reads(store: TimeHistoryStore, key: str, duration: float, repeat: int) -> dict[str, float]:
    """Median times [s] of a 60 s window read: first (cache cleared) and repeated, verified
    and not."""
    mid = duration / 2
    t0, t1 = seconds_to_ns(mid), seconds_to_ns(mid + WINDOW_S)
    chans = ["c0", "c5", "c9"]

    def first() -> None:
        VERIFIED.clear()
        store.read(key, chans, t0, t1, verify="full")

    if store.is_local:  # a file older than the fresh-file margin, as a stored one is
        then = time.time() - 3600
        os.utime(store._full(key), (then, then))
    first_t, off_t, again_t = [], [], []
    first()
    for _ in range(repeat):  # interleaved: the machine's load falls on all three alike
        off_t.append(_timed(lambda: store.read(key, chans, t0, t1, verify="off")))
        first_t.append(_timed(first))
        store.read(key, chans, t0, t1, verify="full")
        again_t.append(_timed(lambda: store.read(key, chans, t0, t1, verify="full")))
    out = {"first_full": statistics.median(first_t), "off": statistics.median(off_t),
           "again_full": statistics.median(again_t)}  # fmt: skip
    return out


def _figures(quick: bool) -> list[dict]:
    duration = 600.0 if quick else 3600.0
    repeat = 9 if quick else 21
    figs = []
    with tempfile.TemporaryDirectory(prefix="ftdb-bench-store-") as tmp:
        store = TimeHistoryStore(Path(tmp, "store").as_posix())
        key, size = _write(store, duration)
        mb = size / 1e6
        data = store.fs.cat_file(store._full(key))
        raw = median_time(lambda: hashlib.sha256(data).digest(), repeat=repeat, warmup=1)
        r = _reads(store, key, duration, repeat)
        extra_s = r["first_full"] - r["off"]
        figs.append(figure(
            "folder: first 60 s window read, verified (full hash)", r["first_full"] * 1e3, "ms",
            r["off"] * 1e3, f"extra <= 1.25 x hashing {mb:.0f} MB in memory ({raw * 1e3:.0f} ms)",
            extra_s <= 1.25 * raw, file_mb=mb, hash_in_memory_ms=raw * 1e3))  # fmt: skip
        figs.append(figure(
            "folder: repeated 60 s window read, verified (cached)", r["again_full"] * 1e3, "ms",
            r["off"] * 1e3, "ratio <= 1.2", r["again_full"] <= 1.2 * r["off"]))  # fmt: skip

        def verify() -> None:
            store.verify_file(key, size=size)

        v = median_time(verify, repeat=repeat, warmup=1)
        figs.append(figure(
            "folder: verify rate (read + hash + footer)", mb / v, "MB/s", mb / raw,
            ">= 0.5 of hashing in memory", mb / v >= 0.5 * mb / raw))  # fmt: skip
    figs += _s3_figures(duration, repeat)
    return figs


def _s3_figures(duration: float, repeat: int) -> list[dict]:
    try:
        from tests.s3_server import new_store_url, s3_environment, s3_server
    except ImportError:  # moto not installed: the folder figures only
        return []
    with s3_server() as endpoint:
        os.environ.update(s3_environment(endpoint))
        store = TimeHistoryStore(new_store_url())
        key, size = _write(store, duration)
        r = _reads(store, key, duration, repeat)
        mb = size / 1e6
        return [
            figure(
                "s3: first 60 s window read, verified (whole object fetched and hashed)",
                r["first_full"] * 1e3,
                "ms",
                r["off"] * 1e3,
                "reported (one GET of the object)",
                True,
                file_mb=mb,
            ),  # fmt: skip
            figure(
                "s3: repeated 60 s window read, verified (cached by ETag)",
                r["again_full"] * 1e3,
                "ms",
                r["off"] * 1e3,
                "ratio <= 1.5",
                r["again_full"] <= 1.5 * r["off"],
            ),  # fmt: skip
        ]


if __name__ == "__main__":
    run_group("store", _figures, __doc__)
