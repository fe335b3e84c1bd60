"""Helpers shared by the readers: magic bytes, time conversion and checks, names and units."""

from __future__ import annotations

import contextlib
import logging
import re
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import replace
from importlib import metadata as importlib_metadata
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.record import Chunk, RateGroup, ReaderError, SourceChannel

# Time units accepted for numeric time columns, as nanoseconds per unit.
TIME_UNITS_NS: dict[str, float] = {
    "ns": 1.0,
    "us": 1e3,
    "µs": 1e3,
    "usec": 1e3,
    "ms": 1e6,
    "msec": 1e6,
    "s": 1e9,
    "sec": 1e9,
    "second": 1e9,
    "seconds": 1e9,
    "min": 60e9,
    "h": 3600e9,
    "hr": 3600e9,
}

# Common names of a time column, in order of preference (compared case-insensitively).
TIME_NAMES: tuple[str, ...] = (
    "time",
    "t",
    "time_s",
    "timestamp",
    "time_ns",
    "time_us",
    "time_ms",
    "irig_time",
    "irigtime",
    "utc",
    "datetime",
)


def read_head(path: str | PathLike[str], n: int, offset: int = 0) -> bytes:
    """Up to ``n`` bytes of the file from ``offset``; ``b""`` on any error (never raises)."""
    try:
        with open(path, "rb") as f:
            if offset:
                f.seek(offset)
            return f.read(n)
    except (OSError, ValueError, TypeError):
        return b""


def arrow_values(col: Any) -> np.ndarray:
    """A primitive Arrow array as numpy without pandas (``Array.to_numpy`` imports it).

    Numbers without nulls: zero-copy, their own dtype. With nulls: float64, NaN for nulls.
    Booleans: uint8 (float64 with NaN when there are nulls). Other types: ``to_numpy``.
    """
    import pyarrow as pa

    typ = col.type
    n = len(col)
    if pa.types.is_integer(typ) or pa.types.is_floating(typ):
        kind = "f" if pa.types.is_floating(typ) else "i" if pa.types.is_signed_integer(typ) else "u"
        dtype = np.dtype(f"{kind}{typ.bit_width // 8}")
        data = col.buffers()[1]
        vals = np.frombuffer(data, dtype=dtype, count=col.offset + n)[col.offset :]
    elif pa.types.is_boolean(typ):
        data = np.frombuffer(col.buffers()[1], dtype=np.uint8)
        vals = np.unpackbits(data, bitorder="little")[col.offset : col.offset + n]
    else:
        return col.to_numpy(zero_copy_only=False)
    if col.null_count == 0:
        return vals
    valid = np.unpackbits(np.frombuffer(col.buffers()[0], dtype=np.uint8), bitorder="little")
    out = vals.astype(np.float64)
    out[~valid[col.offset : col.offset + n].astype(bool)] = np.nan
    return out


def package_version(dist: str) -> str:
    """Installed version of distribution ``dist``, ``"unknown"`` if absent."""
    try:
        return importlib_metadata.version(dist)
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


def ensure_file(path: str | PathLike[str]) -> Path:
    """``path`` as a Path; ReaderError when it is missing, not a file, or empty."""
    p = Path(path)
    if not p.exists():
        raise ReaderError(p, "file does not exist")
    if not p.is_file():
        raise ReaderError(p, "not a regular file")
    if p.stat().st_size == 0:
        raise ReaderError(p, "empty file", offset=0)
    return p


_UNIT_BRACKETS = re.compile(r"^\s*(?P<name>.*?)\s*[\[(](?P<unit>[^\[\]()]*)[\])]\s*$")


def split_name_unit(header: str) -> tuple[str, str | None]:
    """``"alpha [deg]"`` or ``"alpha (deg)"`` -> ``("alpha", "deg")``; else ``(header, None)``."""
    m = _UNIT_BRACKETS.match(header)
    if m and m.group("name"):
        unit = m.group("unit").strip()
        return m.group("name").strip(), unit or None
    return header.strip(), None


def check_unique(path: Path, names: Iterable[str], where: str = "") -> None:
    """ReaderError naming the first duplicated channel name."""
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise ReaderError(path, f"duplicate channel name{where}", channel=name)
        seen.add(name)


def find_time_name(names: Iterable[str], preferred: str | None = None) -> str | None:
    """The time column among ``names``: ``preferred`` when given, else a usual time name."""
    names = list(names)
    if preferred is not None:
        for n in names:
            if n == preferred:
                return n
        for n in names:
            if n.lower() == preferred.lower():
                return n
        return None
    lowered = {n.strip().lower(): n for n in names}
    for cand in TIME_NAMES:
        if cand in lowered:
            return lowered[cand]
    return None


def time_unit_scale(unit: str | None, default: str = "s") -> float | None:
    """Nanoseconds per ``unit`` (``None`` for a unit that is not a time unit)."""
    u = (unit or default).strip()
    return TIME_UNITS_NS.get(u, TIME_UNITS_NS.get(u.lower()))


def require_time_scale(path: Path, unit: str | None, *, channel: str) -> float:
    """Nanoseconds per ``unit``; ReaderError when it is not a time unit."""
    scale = time_unit_scale(unit)
    if scale is None:
        raise ReaderError(path, f"time unit {unit!r} is not a time unit", channel=channel)
    return scale


def time_to_ns(traw: np.ndarray, scale: float) -> np.ndarray:
    """Raw time values times ``scale`` [ns per unit] as int64 ns (integer ns kept exact)."""
    if traw.dtype.kind in "iu" and scale == 1.0:
        return traw.astype(np.int64)
    return np.round(traw.astype(np.float64) * scale).astype(np.int64)


def check_time_chunk(path: Path, t: np.ndarray, last: Any, *, channel: str, row: int) -> None:
    """ReaderError at the first non-finite time of chunk ``t`` or where time decreases.

    ``last``: the last time of the previous chunk (None for the first chunk); ``row``: the
    chunk's first row in the file.
    """
    if t.dtype.kind == "f":
        bad = np.flatnonzero(~np.isfinite(t))
        if bad.size:
            raise ReaderError(
                path, "missing or non-finite time value", channel=channel, row=row + bad[0]
            )
    seq = t if last is None else np.concatenate([[last], t])
    dec = np.flatnonzero(np.diff(seq) < 0)
    if dec.size:
        i = int(dec[0]) + (1 if last is None else 0)
        raise ReaderError(path, "non-monotonic time (decreasing)", channel=channel, row=row + i)


def rate_group(
    path: Path,
    name: str,
    channels: dict[str, SourceChannel],
    *,
    n_rows: int,
    metadata: dict[str, Any],
    loader: Callable[[int], Iterator[Chunk]],
    time_channel: str,
    header_only: bool,
) -> RateGroup:
    """A lazy rate group (without its loader when ``header_only``); ReaderError when empty."""
    if header_only:
        return RateGroup(name, channels, n_rows=n_rows, metadata=metadata)
    if n_rows == 0:
        raise ReaderError(path, "no samples", channel=time_channel)
    return RateGroup(name, channels, n_rows=n_rows, metadata=metadata, loader=loader)


def check_monotonic(
    path: Path, t: np.ndarray, *, channel: str, row_base: int = 0, strict: bool = False
) -> None:
    """ReaderError at the first row where time decreases (or repeats, when ``strict``)."""
    if t.size < 2:
        return
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0) if strict else np.flatnonzero(d < 0)
    if bad.size:
        i = int(bad[0]) + 1
        what = "not increasing" if strict and d[bad[0]] == 0 else "decreasing"
        raise ReaderError(
            path,
            f"non-monotonic time ({what}: {t[i - 1]} ns then {t[i]} ns)",
            channel=channel,
            row=row_base + i,
        )


def get_field(obj: Any, name: str, default: Any = None) -> Any:
    """``obj.name`` or ``obj[name]`` (for profiles given as objects or mappings)."""
    if obj is None:
        return default
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


def qualify_collisions(groups: list[RateGroup], sep: str = "/") -> list[RateGroup]:
    """The groups with every channel whose name occurs in more than one group renamed
    ``<group><sep><name>`` (in each of those groups); names unique in the record are kept."""
    count: dict[str, int] = {}
    for g in groups:
        for name in g.channels:
            count[name] = count.get(name, 0) + 1
    out: list[RateGroup] = []
    for g in groups:
        new = {k: f"{g.name}{sep}{k}" for k in g.channels if count[k] > 1}
        if not new:
            out.append(g)
            continue
        chans = {new.get(k, k): replace(c, name=new.get(k, k)) for k, c in g.channels.items()}
        loader = g.loader
        if loader is not None:
            loader = _renamed_loader(loader, new)
        out.append(replace(g, channels=chans, loader=loader))
    return out


def _renamed_loader(
    loader: Callable[[int], Iterator[Chunk]], new: dict[str, str]
) -> Callable[[int], Iterator[Chunk]]:
    """``loader`` whose chunks carry the channels' new names."""

    def load(max_rows: int) -> Iterator[Chunk]:
        for c in loader(max_rows):
            yield replace(c, values={new.get(k, k): v for k, v in c.values.items()})

    return load


@contextlib.contextmanager
def library_messages(*loggers: str) -> Iterator[list[str]]:
    """Collect what a library would print to stderr while the block runs: records of the
    named loggers (``asammdf - ERROR ...``), Python warnings (numpy RuntimeWarnings; the
    deprecation kinds are dropped) and numpy floating-point notices (ignored). Yields the list
    of one-line messages."""
    messages: list[str] = []

    class _Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            messages.append(" ".join(record.getMessage().split()))

    handler = _Collect(logging.WARNING)
    saved = []
    for name in loggers:
        log = logging.getLogger(name)
        saved.append((log, log.handlers[:], log.propagate))
        log.handlers[:] = [handler]
        log.propagate = False
    try:
        with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
            warnings.simplefilter("always")
            yield messages
        dev = (DeprecationWarning, PendingDeprecationWarning, FutureWarning)  # not for users
        messages.extend(
            " ".join(str(w.message).split()) for w in caught if not issubclass(w.category, dev)
        )
    finally:
        for log, handlers, propagate in saved:
            log.handlers[:] = handlers
            log.propagate = propagate
