"""Test helper: damaged copies of real files, and the outcome of reading each.

Every reader's sample (written by the format's own library, see readers_samples.py, plus the
DataFlash writer and the shared sample files when present) is damaged in one of four ways:
random bytes overwritten, a byte range zeroed, the file cut short, or bytes inserted. Reading
a damaged file may succeed (the damage hit padding or a value) or fail with one ReaderError
line; anything else (another exception, a message over several lines) is a defect.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tests.dataflash_samples import write_dataflash
from tests.readers_samples import SHARED, write_all

KINDS = ("overwrite", "zero", "truncate", "insert")


def sources(folder: Path, shared: Path | None = None) -> list[tuple[Path, str]]:
    """(path, format) of every sample file: written into ``folder``, plus the shared ones."""
    folder.mkdir(parents=True, exist_ok=True)
    out = [(p, fmt) for p, fmt, _ in write_all(folder).values()]
    df = folder / "sample.BIN"
    write_dataflash(df)
    out.append((df, "dataflash"))
    if shared is not None and shared.is_dir():
        out += [(shared / rel, fmt) for rel, fmt in SHARED.items() if (shared / rel).is_file()]
    return out


def damage(data: bytes, kind: str, rng: np.random.Generator) -> bytes:
    """One damaged copy of ``data``."""
    b = bytearray(data)
    n = len(b)
    if kind == "overwrite":
        for i in rng.choice(n, size=min(10, n), replace=False):
            b[int(i)] = int(rng.integers(0, 256))
    elif kind == "zero":
        a = int(rng.integers(0, n))
        b[a : a + int(rng.integers(1, 64))] = bytes(len(b[a : a + 64]))[: len(b[a : a + 64])]
    elif kind == "truncate":
        b = b[: int(rng.integers(1, n))]
    elif kind == "insert":
        a = int(rng.integers(0, n))
        b[a:a] = rng.integers(0, 256, size=int(rng.integers(1, 16)), dtype=np.uint8).tobytes()
    else:
        raise ValueError(f"unknown damage {kind!r}")
    return bytes(b)


@dataclass
class Outcome:
    path: Path
    fmt: str
    kind: str
    status: str  # "read", "error" (one ReaderError line) or "defect"
    message: str = ""


def read_outcome(path: Path, fmt: str, kind: str) -> Outcome:
    """Read ``path`` with its format's reader, all samples loaded."""
    from ingest.readers.registry import get_reader
    from ingest.record import ReaderError

    try:
        get_reader(fmt).read(path).load()
    except ReaderError as e:
        text = str(e)
        bad = "\n" in text or str(path) not in text
        return Outcome(path, fmt, kind, "defect" if bad else "error", text)
    except Exception as e:  # noqa: BLE001 - any other exception is the defect counted here
        return Outcome(path, fmt, kind, "defect", f"{type(e).__name__}: {e}")
    return Outcome(path, fmt, kind, "read")


def damaged_files(
    files: list[tuple[Path, str]], out: Path, per_file: int, seed: int = 0
) -> Iterator[tuple[Path, str, str]]:
    """``per_file`` damaged copies of each file, cycling through the kinds of damage."""
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    for j, (src, fmt) in enumerate(files):
        data = src.read_bytes()
        for k in range(per_file):
            kind = KINDS[(j + k) % len(KINDS)]
            dst = out / f"{j:02d}-{k:03d}-{kind}{''.join(src.suffixes)}"
            dst.write_bytes(damage(data, kind, rng))
            yield dst, fmt, kind
