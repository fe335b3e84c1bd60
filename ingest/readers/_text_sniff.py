"""Delimited text: decoding, delimiter sniffing and the header / units-row layout.

``sniff`` finds the leading comment lines, the delimiter (among ``,`` ``\\t`` ``;`` ``|`` and
runs of blanks: the one that splits the first lines into the most, consistent, fields), a
header row of channel names and an optional units row, and checks that the first data rows
are mostly numbers. ``sniff_file`` keeps its last answer, so that detection and reading sniff
a file once.
"""

from __future__ import annotations

import csv as _csv
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ingest.readers._common import get_field, read_head

SNIFF_BYTES = 64 * 1024
COMMENT_PREFIXES = ("#", "%", "//", ";")
DELIMITERS = (",", "\t", ";", "|", " ")

NUM = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.I)
ISO = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}(\.\d+)?)?(Z|[+-]\d{2}:?\d{2})?$")
IRIG = re.compile(r"^(\d{1,3}):(\d{1,2}):(\d{1,2}):(\d{1,2}(\.\d+)?)$")
HMS = re.compile(r"^(\d{1,2}):(\d{1,2}):(\d{1,2}(\.\d+)?)$")


def is_num(s: str) -> bool:
    return bool(NUM.match(s.strip()))


def decode(raw: bytes) -> str | None:
    if not raw or b"\x00" in raw:
        return None
    for enc in ("utf-8-sig", "latin-1"):
        try:
            text = raw.decode(enc)
        except UnicodeDecodeError:
            # a multi-byte character cut at the end of the sniff window
            try:
                text = raw[:-3].decode(enc)
            except UnicodeDecodeError:
                continue
        bad = sum(1 for c in text if ord(c) < 32 and c not in "\t\r\n\f")
        if bad == 0:
            return text
        return None
    return None


def split_fields(line: str, delim: str) -> list[str]:
    if delim == " ":
        return line.split()
    return [f.strip().strip('"') for f in next(_csv.reader([line], delimiter=delim))]


@dataclass
class Layout:
    delimiter: str
    comments: list[str]
    header: list[str] | None
    units: list[str | None]
    skip_lines: int  # lines before the first data line
    header_line: int  # 1-based line of the header row (or of the first data row)
    sample: list[list[str]]  # first data rows split
    encoding: str = "utf-8"
    meta: dict[str, Any] = field(default_factory=dict)


def text_lines(text: str, complete: bool) -> list[str]:
    lines = text.splitlines()
    if not complete and lines and not text.endswith(("\n", "\r")):
        lines = lines[:-1]  # cut by the sniff window
    return lines


def profile_delimiters(profile: Any) -> tuple[str, ...]:
    d = get_field(profile, "delimiter")
    if d is None:
        return DELIMITERS
    d = str(d)
    named = {
        "tab": "\t",
        "\\t": "\t",
        "space": " ",
        "whitespace": " ",
        "comma": ",",
        "semicolon": ";",
    }
    d = named.get(d.lower(), d)
    return (" ",) if d.isspace() and d != "\t" else (d,)


def sniff(
    path: Path, raw: bytes, complete: bool, delimiters: tuple[str, ...] = DELIMITERS
) -> Layout | None:
    text = decode(raw)
    if text is None:
        return None
    lines = text_lines(text, complete)
    comments: list[str] = []
    i = 0
    while i < len(lines) and (
        not lines[i].strip() or lines[i].lstrip().startswith(COMMENT_PREFIXES)
    ):
        if lines[i].strip():
            comments.append(lines[i].strip())
        i += 1
    body = [ln for ln in lines[i : i + 60]]
    if len(body) < 1:
        return None
    best: tuple[int, str] | None = None
    for d in delimiters:
        rows = [split_fields(ln, d) for ln in body if ln.strip()]
        counts = [len(r) for r in rows]
        if not counts or counts[0] < 2:
            continue
        consistent = sum(1 for c in counts if c == counts[0])
        if consistent < max(1, int(0.9 * len(counts))):
            continue
        score = counts[0] * 1000 + consistent
        if best is None or score > best[0]:
            best = (score, d)
    if best is None:
        return None
    delim = best[1]
    rows = [split_fields(ln, delim) for ln in body]
    first = rows[0]
    header: list[str] | None
    units: list[str | None]
    if all(is_num(f) or ISO.match(f) or IRIG.match(f) or HMS.match(f) for f in first if f):
        header = None
        units = [None] * len(first)
        data_start = 0
    else:
        header = first
        units = [None] * len(first)
        data_start = 1
        if len(rows) > 1:
            r2 = rows[1]

            def nonnum(r: list[str]) -> int:
                return sum(1 for f in r if f and not is_num(f))

            r3_nonnum = nonnum(rows[2]) if len(rows) > 2 else 0
            if len(r2) == len(first) and nonnum(r2) > r3_nonnum:
                units = [u if u else None for u in r2]
                data_start = 2
    sample = [r for r in rows[data_start:] if r]
    if not sample and header is None:
        return None
    # a plausible table: some numeric data in the first rows
    if sample:
        cells = [f for r in sample[:20] for f in r if f]
        if not cells or sum(1 for f in cells if is_num(f)) < 0.5 * len(cells):
            return None
    return Layout(
        delimiter=delim,
        comments=comments,
        header=header,
        units=units,
        skip_lines=i + data_start,
        header_line=i + 1,
        sample=sample,
    )


_SNIFFED: dict[tuple[Any, ...], tuple[bytes, Layout | None]] = {}


def sniff_file(path: Path, delimiters: tuple[str, ...] = DELIMITERS) -> tuple[bytes, Layout | None]:
    """(head bytes, layout) of a file; the last answer is kept, so that detection
    (``can_read``) and ``read`` sniff a file once. Keyed by path, size, mtime and delimiters."""
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino, delimiters)
    hit = _SNIFFED.get(key)
    if hit is not None:
        return hit
    raw = read_head(path, SNIFF_BYTES)
    layout = sniff(path, raw, len(raw) < SNIFF_BYTES, delimiters) if raw else None
    _SNIFFED.clear()
    _SNIFFED[key] = (raw, layout)
    return raw, layout
