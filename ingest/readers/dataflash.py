"""ArduPilot DataFlash ``.BIN`` reader (pymavlink's DFReader index), format name ``"dataflash"``.

A DataFlash log is a stream of messages ``A3 95 <type id>`` + fields packed little-endian as
the type's FMT record declares. pymavlink (``DFReader_binary``) indexes the log: the FMT
records and the byte offset of every message, per type. The samples are then decoded here with
numpy, straight from the file at those offsets, one group at a time, so a group streams in
chunks with bounded memory (pymavlink's own per-message objects would cost ~10 us a message).

* Each message type is one rate group on its own time base (``ATT``, ``RCOU``, ...); a type
  with an instance field (a ``#`` unit in FMTU) is one group per instance, ``IMU[0]``,
  ``IMU[1]``. Channels are named ``<group>.<field>`` (``ATT.Roll``, ``IMU[1].GyrX``), unique
  in the record, as the profile maps them.
* Time: ``TimeUS`` (``TimeMS`` in old logs) as int64 ns since the first stamp of the log.
  ``start_time`` (UTC) from the first GPS message with a week number (``GWk``, ``GMS``; GPS
  to UTC leap seconds from a table), as pymavlink's clock does.
* Values: format multipliers (``c C e E`` x0.01, ``L`` x1e-7) applied, else the FMTU
  multiplier (MULT); float64 for scaled and float fields, integers kept for unscaled integer
  fields. Units from FMTU/UNIT, spelled for ``ingest.units`` (``m/s/s`` -> ``m/s^2``,
  ``degheading`` -> ``deg``, ...); others kept as given (``Gauss``); no FMTU -> ``None``.
* Metadata: ``formats`` (FMT with unit and multiplier ids), ``parameters`` (first value of
  each PARM), ``parameter_changes``, ``messages`` (MSG texts with time), ``warnings``.
* Not read: string and array fields (listed in the group's ``metadata["skipped"]``), types
  without a time field (``metadata["skipped_types"]``), text (``.log``) DataFlash logs,
  msec-clock GPS time of pre-2016 logs (no ``start_time``), a type id redefined mid-log.
* Errors: a log cut inside its last message keeps the complete messages (warning with the
  byte offset); garbage between messages, a message type without FMT, or no data messages
  raise ReaderError with the byte offset.
"""

from __future__ import annotations

import contextlib
import io
import mmap
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import ensure_file, package_version, read_head
from ingest.readers._magic import is_dataflash
from ingest.record import Chunk, RateGroup, ReaderError, RecordData, SourceChannel

NAME = "dataflash"
HEAD = b"\xa3\x95"
FMT_TYPE = 0x80
LOAD_LIMIT_VALUES = 50_000_000  # above this many values in the log the groups stay lazy
META_TYPES = ("FMT", "FMTU", "UNIT", "MULT", "PARM", "MSG")
PADDING_LIMIT = 528  # trailing padding bytes tolerated (pymavlink's block-log allowance)

# format character -> numpy dtype (little-endian, packed) and the multiplier it implies
_DTYPES: dict[str, str] = {
    "a": "(32,)<i2",
    "b": "i1",
    "B": "u1",
    "g": "<f2",
    "h": "<i2",
    "H": "<u2",
    "i": "<i4",
    "I": "<u4",
    "f": "<f4",
    "n": "S4",
    "N": "S16",
    "Z": "S64",
    "c": "<i2",
    "C": "<u2",
    "e": "<i4",
    "E": "<u4",
    "L": "<i4",
    "d": "<f8",
    "M": "u1",
    "q": "<i8",
    "Q": "<u8",
}
_FORMAT_SCALE = {"c": 0.01, "C": 0.01, "e": 0.01, "E": 0.01, "L": 1e-7}
_NOT_NUMERIC = set("nNZa")

# ArduPilot UNIT labels -> spellings ingest.units knows; None: no unit. Others kept as given.
UNIT_SPELLING: dict[str, str | None] = {
    "": None,
    "UNKNOWN": None,
    "instance": None,
    "deg/s/s": "deg/s^2",
    "rad/s/s": "rad/s^2",
    "m/s/s": "m/s^2",
    "degheading": "deg",
    "deglatitude": "deg",
    "deglongitude": "deg",
    "Watt": "W",
    "ppm": "1/min",  # ArduPilot: pulses per minute, not parts per million
}

# GPS - UTC leap seconds, from the date they apply (IERS Bulletin C)
_LEAP = (
    (datetime(2017, 1, 1, tzinfo=UTC), 18),
    (datetime(2015, 7, 1, tzinfo=UTC), 17),
    (datetime(2012, 7, 1, tzinfo=UTC), 16),
    (datetime(2009, 1, 1, tzinfo=UTC), 15),
)
GPS_EPOCH = datetime(1980, 1, 6, tzinfo=UTC)


def can_read(path: str | PathLike[str]) -> bool:
    """True for a DataFlash head: ``A3 95 80`` (an FMT record) with a sane length byte."""
    try:
        return is_dataflash(path)
    except Exception:  # noqa: BLE001 - never raises
        return False


@dataclass
class _Type:
    """One message type: FMT fields, FMTU ids, numpy record dtype, message offsets."""

    type: int
    name: str
    length: int
    format: str
    columns: list[str]
    offsets: np.ndarray
    unit_ids: str = ""
    mult_ids: str = ""
    dtype: np.dtype = field(init=False)
    problem: str | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        names = [c if c else f"_f{i}" for i, c in enumerate(self.columns)]
        if len(names) != len(self.format) or len(set(names)) != len(names):
            self.problem = f"FMT columns {self.columns} do not match format {self.format!r}"
            names = [f"_f{i}" for i in range(len(self.format))]
        self.dtype = np.dtype([(n, _DTYPES[c]) for n, c in zip(names, self.format, strict=True)])
        if self.dtype.itemsize != self.length - 3:
            self.problem = (
                f"FMT length {self.length} does not match format {self.format!r} "
                f"({self.dtype.itemsize + 3} bytes)"
            )

    @property
    def instance_column(self) -> int | None:
        i = self.unit_ids.find("#")
        return i if 0 <= i < len(self.columns) else None

    @property
    def time_column(self) -> tuple[str, int] | None:
        for name, us in (("TimeUS", 1), ("TimeMS", 1000)):
            if name in self.columns and self.format[self.columns.index(name)] in "QqIi":
                return name, us
        return None


@dataclass
class _Group:
    """One rate group: a type (and instance), its message offsets and channel layout."""

    name: str
    mtype: _Type
    offsets: np.ndarray
    instance: Any
    time_name: str
    time_us: int
    channels: dict[str, tuple[str, str, float]]  # channel -> (column, format char, scale)


def _records(path: Path, offsets: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """The messages at ``offsets`` (header excluded) as records of ``dtype``, copied."""
    n = int(offsets.size)
    width = dtype.itemsize
    if n == 0:
        return np.empty(0, dtype=dtype)
    gran = mmap.ALLOCATIONGRANULARITY
    lo = int(offsets[0]) // gran * gran
    hi = int(offsets[-1]) + 3 + width
    with (
        open(path, "rb") as f,
        mmap.mmap(f.fileno(), hi - lo, access=mmap.ACCESS_READ, offset=lo) as mm,
    ):
        buf = np.frombuffer(mm, dtype=np.uint8)
        rows = np.lib.stride_tricks.as_strided(
            buf, shape=(buf.size - width + 1, width), strides=(1, 1)
        )
        out = rows[offsets - lo + 3].copy()
        del rows, buf
    return out.view(dtype).reshape(n)


def _text(b: bytes) -> str:
    return b.split(b"\0", 1)[0].decode("utf-8", "replace")


@contextlib.contextmanager
def _quiet_fd2() -> Iterator[None]:
    """Silence file descriptor 2: pymavlink's C indexer prints a line per bad byte there."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _index(p: Path) -> Any:
    """pymavlink's DFReader_binary index of the log (formats, offsets), without its clock."""
    from pymavlink.DFReader import DFReader_binary

    class _Index(DFReader_binary):
        def init_clock(self) -> None:  # the clock pass walks the log in Python: not needed
            self.clock = None

    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out), _quiet_fd2():
            reader = _Index(str(p))
    except Exception as e:  # noqa: BLE001 - pymavlink raises several types
        note = " ".join(out.getvalue().split())[:160]
        raise ReaderError(p, f"corrupt DataFlash log: {type(e).__name__}: {e} {note}") from None
    return reader


def _message_types(p: Path, reader: Any) -> dict[int, _Type]:
    types: dict[int, _Type] = {}
    for tid, fmt in reader.formats.items():
        offs = reader.offsets[tid] if tid < len(reader.offsets) else []
        try:
            types[tid] = _Type(
                tid,
                fmt.name,
                int(fmt.len),
                fmt.format,
                list(fmt.columns),
                np.asarray(offs, dtype=np.int64),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise ReaderError(p, f"FMT record of type {tid} ({fmt.name}) is invalid: {e}") from None
    return types


def _check_layout(p: Path, types: dict[int, _Type], size: int) -> list[str]:
    """ReaderError at the first byte that is not a message; warnings for a cut last one."""
    offs = [t.offsets for t in types.values() if t.offsets.size]
    if not offs:
        raise ReaderError(p, "no complete DataFlash message", offset=0)
    lens = [
        np.full(t.offsets.size, t.length, dtype=np.int64) for t in types.values() if t.offsets.size
    ]
    o = np.concatenate(offs)
    order = np.argsort(o, kind="stable")
    o = o[order]
    ends = o + np.concatenate(lens)[order]
    if o[0] != 0:
        raise ReaderError(p, "bytes before the first message", offset=0)
    gaps = np.flatnonzero(o[1:] != ends[:-1])
    if gaps.size:
        at = int(ends[gaps[0]])
        raise ReaderError(p, f"corrupt DataFlash log: {_describe(p, at, types)}", offset=at)
    warnings: list[str] = []
    end = int(ends[-1])
    if end > size:  # the indexer listed a message the file cuts short: drop it
        cut = int(o[-1])
        for t in types.values():
            if t.offsets.size and int(t.offsets[-1]) == cut:
                t.offsets = t.offsets[:-1]
        warnings.append(f"truncated: incomplete last message at byte offset {cut} ignored")
    elif end < size:
        tail = read_head(p, size - end, end)
        if tail[:2] == HEAD and len(tail) >= 3 and tail[2] in types:
            length = types[tail[2]].length
            if end + length > size:
                warnings.append(f"truncated: incomplete last message at byte offset {end} ignored")
                return warnings
        if len(tail) < PADDING_LIMIT and (tail.strip(b"\x00") == b"" or tail.strip(b"\xff") == b""):
            warnings.append(
                f"{len(tail)} padding bytes after the last message (byte offset {end}) ignored"
            )
        else:
            raise ReaderError(p, f"corrupt DataFlash log: {_describe(p, end, types)}", offset=end)
    return warnings


def _describe(p: Path, at: int, types: dict[int, _Type] | None = None) -> str:
    head = read_head(p, 3, at)
    if head[:2] == HEAD and len(head) == 3 and types is not None and head[2] not in types:
        return f"message type {head[2]} has no FMT record"
    return f"bytes {head.hex(' ')} are not a message header"


def _fmtu(p: Path, types: dict[int, _Type], by_name: dict[str, _Type]) -> tuple[dict, dict]:
    """Apply FMTU unit/multiplier ids to the types; return the UNIT and MULT tables."""
    units: dict[str, str] = {}
    mults: dict[str, float] = {}
    if "UNIT" in by_name and {"Id", "Label"} <= set(by_name["UNIT"].columns):
        u = by_name["UNIT"]
        for r in _records(p, u.offsets, u.dtype):
            units[chr(int(r["Id"]) & 0xFF)] = _text(r["Label"])
    if "MULT" in by_name and {"Id", "Mult"} <= set(by_name["MULT"].columns):
        m = by_name["MULT"]
        for r in _records(p, m.offsets, m.dtype):
            mults[chr(int(r["Id"]) & 0xFF)] = float(f"{float(r['Mult']):.7g}")
    if "FMTU" in by_name and {"FmtType", "UnitIds", "MultIds"} <= set(by_name["FMTU"].columns):
        f = by_name["FMTU"]
        for r in _records(p, f.offsets, f.dtype):
            t = types.get(int(r["FmtType"]))
            if t is not None:
                t.unit_ids = _text(r["UnitIds"])
                t.mult_ids = _text(r["MultIds"])
    return units, mults


def _channel_layout(
    t: _Type, units: dict[str, str], mults: dict[str, float], group: str
) -> tuple[dict[str, tuple[str, str, float]], dict[str, SourceChannel], list[str]]:
    """Channel -> (column, format char, scale); headers; skipped columns."""
    tname = t.time_column[0] if t.time_column else None
    inst = t.instance_column
    layout: dict[str, tuple[str, str, float]] = {}
    headers: dict[str, SourceChannel] = {}
    skipped: list[str] = []
    for i, (col, ch) in enumerate(zip(t.columns, t.format, strict=True)):
        if col == tname or i == inst:
            continue
        if ch in _NOT_NUMERIC:
            skipped.append(col)
            continue
        uid = t.unit_ids[i] if i < len(t.unit_ids) else None
        mid = t.mult_ids[i] if i < len(t.mult_ids) else None
        label = units.get(uid) if uid is not None else None
        unit = UNIT_SPELLING.get(label, label) if label is not None else None
        mult = mults.get(mid) if mid is not None else None
        scale = _FORMAT_SCALE.get(ch) or (mult if mult else 1.0)
        name = f"{group}.{col}"
        meta = {"dataflash_format": ch, "scale": scale}
        if label is not None:
            meta["dataflash_unit"] = label
        if mid is not None:
            meta["dataflash_mult"] = mid
        layout[name] = (t.dtype.names[i], ch, scale)
        headers[name] = SourceChannel(name, None, unit, None, meta)
    return layout, headers, skipped


def _values(rec: np.ndarray, col: str, ch: str, scale: float) -> np.ndarray:
    v = rec[col]
    if scale != 1.0:
        return v.astype(np.float64) * scale
    if v.dtype.kind == "f":
        return v.astype(np.float64)
    return v.copy()


def _time_ns(rec: np.ndarray, g: _Group, t0_us: int) -> np.ndarray:
    raw = rec[g.mtype.dtype.names[g.mtype.columns.index(g.time_name)]].astype(np.int64)
    return (raw * g.time_us - t0_us) * 1000


def _chunks(p: Path, g: _Group, t0_us: int, max_rows: int) -> Iterator[Chunk]:
    last = None
    n = int(g.offsets.size)
    for start in range(0, n, max_rows):
        offs = g.offsets[start : start + max_rows]
        rec = _records(p, offs, g.mtype.dtype)
        t = _time_ns(rec, g, t0_us)
        seq = t if last is None else np.concatenate([[last], t])
        dec = np.flatnonzero(np.diff(seq) < 0)
        if dec.size:
            i = int(dec[0]) + (1 if last is None else 0)
            raise ReaderError(
                p,
                "non-monotonic time (decreasing)",
                channel=f"{g.name}.{g.time_name}",
                row=start + i,
                offset=int(offs[i]),
            )
        last = int(t[-1])
        vals = {k: _values(rec, col, ch, s) for k, (col, ch, s) in g.channels.items()}
        yield Chunk(start, t, vals)


def _leap_seconds(t: datetime) -> int:
    for since, leap in _LEAP:
        if t >= since:
            return leap
    return 14


def _groups(
    p: Path, types: dict[int, _Type], units: dict, mults: dict
) -> tuple[list[tuple[_Group, dict[str, SourceChannel], list[str]]], dict[str, str]]:
    out = []
    skipped_types: dict[str, str] = {}
    for tid in sorted(types, key=lambda k: types[k].offsets[0] if types[k].offsets.size else -1):
        t = types[tid]
        if t.name in META_TYPES or t.offsets.size == 0:
            continue
        tc = t.time_column
        if t.problem is not None:
            skipped_types[t.name] = t.problem
            continue
        if tc is None:
            skipped_types[t.name] = "no TimeUS/TimeMS field"
            continue
        inst = t.instance_column
        if inst is None:
            parts = [(t.name, None, t.offsets)]
        else:
            col = t.dtype.names[inst]
            sub = np.dtype(
                {
                    "names": [col],
                    "formats": [t.dtype.fields[col][0]],
                    "offsets": [t.dtype.fields[col][1]],
                    "itemsize": t.dtype.itemsize,
                }
            )
            ivals = _records(p, t.offsets, sub)[col]
            parts = []
            for v in np.unique(ivals):
                label = _text(v) if isinstance(v, bytes) else str(int(v))
                parts.append((f"{t.name}[{label}]", label, t.offsets[ivals == v]))
            t.offsets = t.offsets[:0]  # the instances hold their own offsets now
        for gname, label, offs in parts:
            layout, headers, skipped = _channel_layout(t, units, mults, gname)
            g = _Group(gname, t, offs, label, tc[0], tc[1], layout)
            out.append((g, headers, skipped))
    return out, skipped_types


def _meta_messages(p: Path, by_name: dict[str, _Type], t0_us: int) -> dict[str, Any]:
    meta: dict[str, Any] = {"parameters": {}, "parameter_changes": [], "messages": []}

    def times(t: _Type, rec: np.ndarray) -> list[int | None]:
        tc = t.time_column
        if tc is None:
            return [None] * rec.size
        raw = rec[t.dtype.names[t.columns.index(tc[0])]].astype(np.int64)
        return [int(v) for v in (raw * tc[1] - t0_us) * 1000]

    if "PARM" in by_name and {"Name", "Value"} <= set(by_name["PARM"].columns):
        t = by_name["PARM"]
        rec = _records(p, t.offsets, t.dtype)
        params = meta["parameters"]
        for tn, r in zip(times(t, rec), rec, strict=True):
            name, value = _text(r["Name"]), float(f"{float(r['Value']):.7g}")
            if name not in params:
                params[name] = value
            elif value != _current(meta, name):
                meta["parameter_changes"].append((tn, name, value))
    if "MSG" in by_name and "Message" in by_name["MSG"].columns:
        t = by_name["MSG"]
        rec = _records(p, t.offsets, t.dtype)
        meta["messages"] = [
            {"time_ns": tn, "text": _text(r["Message"])}
            for tn, r in zip(times(t, rec), rec, strict=True)
        ]
    return meta


def _current(meta: dict[str, Any], name: str) -> float:
    for _, n, v in reversed(meta["parameter_changes"]):
        if n == name:
            return v
    return meta["parameters"][name]


def _start_time(p: Path, groups: list[_Group], t0_us: int) -> datetime | None:
    best: tuple[int, datetime] | None = None
    for g in groups:
        cols = g.mtype.columns
        if g.mtype.name not in ("GPS", "GPS2") or not {"GWk", "GMS", "TimeUS"} <= set(cols):
            continue
        rec = _records(p, g.offsets, g.mtype.dtype)
        names = g.mtype.dtype.names
        week = rec[names[cols.index("GWk")]].astype(np.int64)
        ok = np.flatnonzero(week > 0)
        if not ok.size:
            continue
        i = int(ok[0])
        tus = int(rec[names[cols.index("TimeUS")]][i])
        gms = int(rec[names[cols.index("GMS")]][i])
        gps = GPS_EPOCH + timedelta(weeks=int(week[i]), milliseconds=gms)
        utc = gps - timedelta(seconds=_leap_seconds(gps))
        start = utc - timedelta(microseconds=tus - t0_us)
        if best is None or tus < best[0]:
            best = (tus, start)
    return None if best is None else best[1]


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read a DataFlash log: one rate group per message type (and instance)."""
    p = ensure_file(path)
    if not can_read(p):
        raise ReaderError(p, "not a DataFlash log (no FMT record A3 95 80 at the start)", offset=0)
    size = p.stat().st_size
    reader = _index(p)
    try:
        types = _message_types(p, reader)
    finally:
        with contextlib.suppress(Exception):
            reader.close()
    warnings = _check_layout(p, types, size)
    by_name = {t.name: t for t in types.values() if t.problem is None}
    units, mults = _fmtu(p, types, by_name)
    specs, skipped_types = _groups(p, types, units, mults)
    if not specs:
        raise ReaderError(
            p,
            "no data messages (the log holds only FMT/FMTU/UNIT/MULT/PARM/MSG records "
            "or ends before its first data message)",
            offset=size,
        )
    firsts = []
    for g, _, _ in specs:
        rec = _records(p, g.offsets[:1], g.mtype.dtype)
        firsts.append(
            int(rec[g.mtype.dtype.names[g.mtype.columns.index(g.time_name)]][0]) * g.time_us
        )
    t0_us = min(firsts)
    n_values = sum(int(g.offsets.size) * (len(g.channels) + 1) for g, _, _ in specs)
    lazy = n_values > LOAD_LIMIT_VALUES
    groups: list[RateGroup] = []
    for g, headers, skipped in specs:
        gmeta: dict[str, Any] = {"message": g.mtype.name, "type_id": g.mtype.type}
        if g.instance is not None:
            gmeta["instance"] = g.instance
            gmeta["instance_field"] = g.mtype.columns[g.mtype.instance_column or 0]
        if skipped:
            gmeta["skipped"] = skipped
        n = int(g.offsets.size)
        if header_only:
            groups.append(RateGroup(g.name, headers, n_rows=n, metadata=gmeta))
        elif lazy:
            groups.append(
                RateGroup(
                    g.name,
                    headers,
                    n_rows=n,
                    metadata=gmeta,
                    loader=lambda max_rows, g=g: _chunks(p, g, t0_us, max_rows),
                )
            )
        else:
            (chunk,) = list(_chunks(p, g, t0_us, max(n, 1)))
            chans = {
                k: SourceChannel(k, chunk.values[k], h.unit, h.description, h.metadata)
                for k, h in headers.items()
            }
            groups.append(RateGroup(g.name, chans, time=chunk.time, metadata=gmeta))
    meta = _meta_messages(p, by_name, t0_us)
    meta["formats"] = {
        t.name: {
            "type": t.type,
            "length": t.length,
            "format": t.format,
            "columns": list(t.columns),
            "units": t.unit_ids,
            "multipliers": t.mult_ids,
        }
        for t in types.values()
    }
    meta["units"] = units
    meta["multipliers"] = mults
    meta["time_origin_us"] = t0_us
    meta["skipped_types"] = skipped_types
    meta["warnings"] = warnings
    start = _start_time(p, [g for g, _, _ in specs], t0_us)
    return RecordData(groups, meta, start, NAME, __name__, package_version("pymavlink"), p)
