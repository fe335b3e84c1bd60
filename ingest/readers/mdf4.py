"""ASAM MDF reader (asammdf), format name ``"mdf4"`` (MDF 4.x; MDF 3.x also accepted).

Each channel group is its own rate group on its own master time base; groups are never merged
or resampled. Physical values use the conversion rules stored in the file (linear, rational,
tabular, algebraic). Channels whose conversion is value-to-text keep their raw numeric values
and carry the text table in ``metadata["value_to_text"]``. Units and comments come from the
file (XML comments reduced to their ``<TX>`` text). ``start_time`` is the header start time
(UTC). Channels keep the file's names; a name found in more than one channel group is
named ``<group>/<name>`` in each (``fast/alpha``, ``slow/alpha``). Non-numeric channels
(strings, byte arrays, structures) are skipped and listed in the group's
``metadata["skipped"]``. Small files are loaded at once; above ``LOAD_LIMIT_VALUES``
groups stay lazy and ``iter_chunks`` reads ``max_rows`` records at a time (asammdf
``record_offset``/``record_count``), so memory stays bounded.
"""

from __future__ import annotations

import gc
import re
import sys
import zlib
from collections.abc import Iterator
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._common import (
    ensure_file,
    library_messages,
    package_version,
    qualify_collisions,
)
from ingest.readers._magic import is_mdf
from ingest.record import Chunk, RateGroup, ReaderError, RecordData, SourceChannel

NAME = "mdf4"
_TX = re.compile(r"<TX>(.*?)</TX>", re.S)
MASTER_TYPES = (2, 3)  # MDF4 cn_type master / virtual master
CORRUPT = "corrupt or truncated MDF file"
LOAD_LIMIT_VALUES = 50_000_000  # above this many values the groups stay lazy (streamed)
MAX_TIME_S = 9.2e9  # |t| beyond this does not fit int64 nanoseconds: corrupt, not a time


def can_read(path: str | PathLike[str]) -> bool:
    """True for an MDF identification block (``MDF     `` or ``UnFinMF ``, version 3 or 4)."""
    try:
        return is_mdf(path)
    except Exception:  # noqa: BLE001 - never raises
        return False


def _text(comment: Any) -> str | None:
    if not comment:
        return None
    s = str(comment)
    if s.lstrip().startswith("<"):
        m = _TX.search(s)
        s = m.group(1) if m else ""
    s = " ".join(s.split())
    return s or None


def _is_text_conversion(conv: Any) -> bool:
    # MDF4 conversion types 7 (value to text), 8 (range to text), 11 (text to text)
    return conv is not None and getattr(conv, "conversion_type", None) in (7, 8, 11)


KNOWN_CONVERSIONS = frozenset(range(12))  # MDF4 cc_type 0 (identity) .. 11 (bitfield text)
ALGEBRAIC = 3
_PROBE = np.array([0.5, 1.5, 2.5, 7.25])
_IDENTITY = frozenset({"X", "X1", "X*1", "1*X", "X+0", "0+X", "X/1"})


def check_conversion(p: Path, name: str, conv: Any) -> None:
    """Evaluate a channel's conversion rule on a few probe values before any sample is read.

    asammdf returns the raw values without a word when it cannot evaluate an algebraic
    formula (for example without sympy, or an unknown conversion type): that channel would be
    stored unconverted and pass every check. Raises ReaderError naming the channel and rule
    when the rule is unknown, fails, or leaves a non-identity formula's values unchanged."""
    if conv is None:
        return
    kind = getattr(conv, "conversion_type", None)
    if kind not in KNOWN_CONVERSIONS:
        raise ReaderError(p, f"unsupported MDF conversion type {kind!r}", channel=name)
    if _is_text_conversion(conv) or kind in (9, 10):
        return  # text tables: kept raw with the table in the metadata, by design
    formula = str(getattr(conv, "formula", "") or "") if kind == ALGEBRAIC else ""
    rule = f"formula {formula!r}" if formula else f"conversion type {kind}"
    try:
        with library_messages("asammdf") as noise:
            out = np.asarray(conv.convert(_PROBE.copy()), dtype=np.float64)
    except Exception as e:  # noqa: BLE001 - asammdf and sympy raise many types
        msg = " ".join(str(e).split())[:200]
        raise ReaderError(
            p, f"{rule} cannot be evaluated ({type(e).__name__}: {msg})", channel=name
        ) from None
    if noise:
        raise ReaderError(p, f"{rule} cannot be evaluated ({noise[0][:200]})", channel=name)
    if out.shape != _PROBE.shape:
        raise ReaderError(p, f"{rule} gives {out.shape} values for {_PROBE.size}", channel=name)
    unchanged = np.array_equal(out, _PROBE)
    if kind == ALGEBRAIC and unchanged and "".join(formula.split()) not in _IDENTITY:
        raise ReaderError(
            p,
            f"{rule} was not evaluated (the values came back raw; is sympy installed?)",
            channel=name,
        )


def _conversion_table(conv: Any) -> dict[str, str]:
    out: dict[str, str] = {}
    try:
        d = conv.metadata() if hasattr(conv, "metadata") else {}
        out["conversion"] = str(d)[:2000]
    except Exception:  # noqa: BLE001 - best effort
        pass
    return out


_BLOCK_AT = re.compile(r'Expected "(##\w\w)" block @0x([0-9a-fA-F]+)')


_DEFLATE = re.compile(r"^(?:Error -?\d+:?\s*)+(?:while decompressing data:\s*)?(.*)$")


def _library_error(p: Path, e: Exception, what: str, channel: str | None = None) -> ReaderError:
    """One line for a library exception: zlib's (``Error -3 ...``) and asammdf's block errors
    in plain words, with the byte offset when asammdf gives one."""
    text = " ".join(str(e).split())
    deflate = _DEFLATE.match(text)
    if isinstance(e, zlib.error) or deflate:
        reason = deflate.group(1) if deflate else text
        return ReaderError(
            p,
            f"{what}: corrupt compressed data block ({reason or 'deflate error'})",
            channel=channel,
        )
    m = _BLOCK_AT.search(text)
    if m:
        return ReaderError(
            p,
            f"{what}: corrupt block (expected {m.group(1)})",
            channel=channel,
            offset=int(m.group(2), 16),
        )
    return ReaderError(p, f"{what}: {type(e).__name__}: {text}", channel=channel)


def _select_error(p: Path, mdf: Any, gname: str, select: list, kw: dict, e: Exception):
    """The error of the first channel that fails when read alone (``select`` hides it behind
    a KeyError), else ``e`` in one line."""
    what = f"cannot read channel group {gname!r}"
    for name, gi, ci, txt in select:
        try:
            with library_messages("asammdf"):
                mdf.get(group=gi, index=ci, raw=txt, **kw)
        except Exception as err:  # noqa: BLE001 - asammdf raises many types
            return _library_error(p, err, what, name)
    return _library_error(p, e, what)


def _open(p: Path, mdf_class: Any) -> tuple[Any, list[str]]:
    """``MDF(p)`` and the library's messages; ReaderError when it fails. The half-built
    object of a failed open is collected here, its ``__del__`` error kept off stderr."""
    err = None
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _info: None
    try:
        try:
            with library_messages("asammdf") as noise:
                mdf = mdf_class(p)
        except Exception as e:  # noqa: BLE001 - asammdf raises many types on bad files
            err = _library_error(p, e, CORRUPT)
        if err is not None:
            gc.collect()
            raise err
    finally:
        sys.unraisablehook = hook
    return mdf, noise


def _start_time(mdf: Any) -> datetime | None:
    st = getattr(mdf.header, "start_time", None)
    if not isinstance(st, datetime):
        return None
    return st.replace(tzinfo=UTC) if st.tzinfo is None else st.astimezone(UTC)


def read(
    path: str | PathLike[str], *, profile: Any = None, header_only: bool = False
) -> RecordData:
    """Read an MDF file: one rate group per channel group."""
    from asammdf import MDF

    p = ensure_file(path)
    if not is_mdf(p):
        raise ReaderError(p, "not an MDF file (identification block missing)", offset=0)
    mdf, noise = _open(p, MDF)
    version = package_version("asammdf")
    groups: list[RateGroup] = []
    used: set[str] = set()
    try:
        for gi, grp in enumerate(mdf.groups):
            cg = grp.channel_group
            master = mdf.masters_db.get(gi)
            acq = getattr(cg, "acq_name", "") or _text(getattr(cg, "comment", "")) or ""
            gname = acq if acq and acq not in used else f"cg{gi}" + (f":{acq}" if acq else "")
            used.add(gname)
            channels: dict[str, SourceChannel] = {}
            select: list[tuple[str, int, int, bool]] = []
            skipped: list[str] = []
            for ci, ch in enumerate(grp.channels):
                if ci == master or getattr(ch, "channel_type", 0) in MASTER_TYPES:
                    continue
                if getattr(ch, "data_type", 0) in (6, 7, 8, 9, 10, 11, 12, 13, 14, 15):
                    skipped.append(ch.name)  # strings, byte arrays, MIME, CANopen types
                    continue
                if getattr(ch, "component_addr", 0):
                    skipped.append(ch.name)  # arrays and structures (composed channels)
                    continue
                name = ch.name
                if name in channels:
                    name = f"{ch.name}#{ci}"
                if not header_only:
                    if ch.conversion is None and getattr(ch, "conversion_addr", 0):
                        raise ReaderError(
                            p,
                            "conversion block the library could not load (unknown type?)",
                            channel=name,
                            offset=int(ch.conversion_addr),
                        )
                    check_conversion(p, name, ch.conversion)
                text_conv = _is_text_conversion(ch.conversion)
                meta: dict[str, Any] = {"mdf_group": gi, "mdf_index": ci}
                if text_conv:
                    meta["value_to_text"] = _conversion_table(ch.conversion)
                unit = ch.unit if not text_conv else None
                channels[name] = SourceChannel(name, None, unit or None, _text(ch.comment), meta)
                select.append((name, gi, ci, text_conv))
            n = int(getattr(cg, "cycles_nr", 0))
            gmeta = {
                "mdf_group": gi,
                "comment": _text(getattr(cg, "comment", "")),
                "master": grp.channels[master].name if master is not None else None,
            }
            if skipped:
                gmeta["skipped"] = skipped
            if not channels:
                continue
            groups.append(
                RateGroup(
                    gname,
                    channels,
                    n_rows=n,
                    metadata=gmeta,
                    loader=None if header_only else _loader(p, mdf, gname, select, n),
                )
            )
        meta = {
            "mdf_version": str(mdf.version),
            "comment": _text(getattr(mdf.header, "comment", "")),
            "author": getattr(mdf.header, "author", None),
            "project": getattr(mdf.header, "project", None),
            "subject": getattr(mdf.header, "subject", None),
        }
        start = _start_time(mdf)
        groups = qualify_collisions(groups)
        size = sum((g.n_rows or 0) * (len(g.channels) + 1) for g in groups)
        if not header_only and size <= LOAD_LIMIT_VALUES:
            groups = [g.load() for g in groups]  # small file: all in memory, file closed
            mdf.close()
    except ReaderError:
        raise
    except Exception as e:  # noqa: BLE001
        raise _library_error(p, e, CORRUPT) from None
    if noise:
        meta["warnings"] = [f"asammdf: {m}" for m in dict.fromkeys(noise)]
    return RecordData(groups, meta, start, NAME, __name__, version, Path(p))


def _samples(p: Path, name: str, sig: Any) -> np.ndarray:
    v = np.asarray(sig.samples)
    if v.ndim != 1:
        raise ReaderError(p, f"array channel of shape {v.shape[1:]} not supported", channel=name)
    if v.dtype.kind in "SUO":
        try:
            v = v.astype(np.float64)
        except (TypeError, ValueError):
            raise ReaderError(p, f"non-numeric samples (dtype {v.dtype})", channel=name) from None
    return v.astype(np.uint8) if v.dtype.kind == "b" else v


def _loader(p: Path, mdf: Any, gname: str, select: list[tuple[str, int, int, bool]], n_rows: int):
    """Chunks of ``max_rows`` records, read with asammdf's record_offset/record_count."""
    phys = [(None, g, c) for _, g, c, txt in select if not txt]
    raw = [(None, g, c) for _, g, c, txt in select if txt]

    def load(max_rows: int) -> Iterator[Chunk]:
        step = max_rows if n_rows > 0 else None  # unknown count: one read
        start, last = 0, None
        while True:
            try:
                kw = {"record_offset": start, "record_count": step}
                with library_messages("asammdf"):
                    sig_phys = mdf.select(phys, **kw) if phys else []
                    sig_raw = mdf.select(raw, raw=True, **kw) if raw else []
            except Exception as e:  # noqa: BLE001
                raise _select_error(p, mdf, gname, select, kw, e) from None
            it_p, it_r = iter(sig_phys), iter(sig_raw)
            values: dict[str, np.ndarray] = {}
            ts = None
            for name, _, _, txt in select:
                sig = next(it_r) if txt else next(it_p)
                values[name] = _samples(p, name, sig)
                if ts is None:
                    ts = np.asarray(sig.timestamps, dtype=np.float64)
            assert ts is not None
            if ts.size == 0:
                return
            bad = np.flatnonzero(~np.isfinite(ts))
            if bad.size:
                raise ReaderError(
                    p, f"missing time value in group {gname!r}", row=start + int(bad[0])
                )
            far = np.flatnonzero(np.abs(ts) > MAX_TIME_S)
            if far.size:
                raise ReaderError(
                    p,
                    f"time value {ts[far[0]]:.6g} s out of range in group {gname!r}",
                    row=start + int(far[0]),
                )
            t = np.round(ts * 1e9).astype(np.int64)
            seq = t if last is None else np.concatenate([[last], t])
            dec = np.flatnonzero(np.diff(seq) < 0)
            if dec.size:
                i = start + int(dec[0]) + (1 if last is None else 0)
                raise ReaderError(p, f"non-monotonic time in group {gname!r}", row=i)
            last = int(t[-1])
            for a in range(0, t.shape[0], max_rows):
                b = min(a + max_rows, t.shape[0])
                yield Chunk(start + a, t[a:b], {k: v[a:b] for k, v in values.items()})
            start += t.shape[0]
            if step is None or t.shape[0] < step or start >= n_rows:
                return

    return load
