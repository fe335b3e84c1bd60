"""Delimited text: the table parse, in blocks of rows.

``iter_raw`` parses with ``pyarrow.csv`` for delimited files, slice by slice (text cut at a
line end, each slice parsed on all cores), and with pandas' C parser for blank-separated files;
a parse error is reported by ``locate_bad_cell`` (row, channel, cell).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ingest.readers._text_columns import ColumnSpec
from ingest.readers._text_sniff import is_num, split_fields
from ingest.record import ReaderError


def locate_bad_cell(path: Path, spec: ColumnSpec) -> ReaderError:
    """Slow scan for the first malformed row or non-numeric cell (error path only)."""
    ncol = len(spec.names)
    with open(path, encoding="utf-8-sig", errors="replace", newline="") as f:
        for lineno, line in enumerate(f, start=1):
            if lineno <= spec.layout.skip_lines or not line.strip():
                continue
            fields = split_fields(line.rstrip("\r\n"), spec.layout.delimiter)
            if len(fields) != ncol:
                more = "wrong delimiter or truncated row" if len(fields) < ncol else "extra fields"
                return ReaderError(
                    path, f"expected {ncol} fields, found {len(fields)} ({more})", row=lineno
                )
            for k, v in enumerate(fields):
                if k == spec.time_index and spec.time_kind != "num":
                    continue
                if v and not is_num(v):
                    return ReaderError(
                        path,
                        f"text in numeric column: {v[:40]!r}",
                        channel=spec.names[k],
                        row=lineno,
                    )
    return ReaderError(path, "could not parse the table")


def float_values(col: Any) -> np.ndarray:
    """A float64 Arrow array as numpy with NaN for nulls (no pandas round trip)."""
    n = len(col)
    validity, data = col.buffers()[:2]
    vals = np.frombuffer(data, dtype=np.float64, count=col.offset + n)[col.offset :]
    if col.null_count == 0:
        return vals
    vals = vals.copy()
    bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")
    vals[~bits[col.offset : col.offset + n].astype(bool)] = np.nan
    return vals


def has_line_ends(buf: bytearray, end: int, n: int) -> bool:
    """True when ``buf[:end]`` holds at least ``n`` line ends (LF, or CR in CR-only files)."""
    for sep in (b"\n", b"\r"):
        pos, found = -1, 0
        while found < n:
            pos = buf.find(sep, pos + 1, end)
            if pos < 0:
                break
            found += 1
        if found >= n:
            return True
    return False


def line_slices(path: Path, size: int, skip_lines: int) -> Iterator[memoryview]:
    """The file's bytes in slices of about ``size`` bytes, each ending at a line end; the first
    slice holds at least ``skip_lines + 1`` line ends (the lines pyarrow skips, then data)."""
    with open(path, "rb", buffering=0) as fh:
        rest = b""
        need = skip_lines + 1
        total = os.fstat(fh.fileno()).st_size
        while True:
            # no bigger than what is left (zero-filling 32 MB costs ~30 ms for a small file)
            buf = bytearray(len(rest) + max(1, min(size, total - fh.tell() + 1)))
            buf[: len(rest)] = rest
            end = len(rest)
            while end < len(buf):  # a raw read may return less than asked
                n = fh.readinto(memoryview(buf)[end:])
                if not n:
                    break
                end += n
            if end == len(rest):  # end of file
                if end:
                    yield memoryview(buf)[:end]
                return
            view = memoryview(buf)[:end]
            cut = max(buf.rfind(b"\n", 0, end), buf.rfind(b"\r", 0, end))
            if cut < 0 or (need and not has_line_ends(buf, end, need)):
                rest = bytes(view)  # a line (or the header) longer than a slice: read on
                continue
            need = 0
            yield view[: cut + 1]
            rest = bytes(view[cut + 1 :])


def iter_raw(
    path: Path,
    spec: ColumnSpec,
    block_bytes: int,
    slice_blocks: int,
    columns: list[str] | None = None,
) -> Iterator[tuple[int, dict[str, Any]]]:
    """Yield (start_row, {column: array}) blocks; time column raw (float64 or str).

    ``columns``: convert only these (and the time column); every column when None.
    """
    import pyarrow as pa

    names = spec.names
    tname = names[spec.time_index]
    start = 0
    if spec.layout.delimiter == " ":
        import pandas as pd

        dtypes: dict[str, Any] = {n: np.float64 for n in names}
        if spec.time_kind != "num":
            dtypes[tname] = str
        try:
            reader = pd.read_csv(
                path,
                sep=r"\s+",
                header=None,
                names=names,
                skiprows=spec.layout.skip_lines,
                dtype=dtypes,
                chunksize=max(1000, block_bytes // (16 * len(names))),
                engine="c",
            )
            for df in reader:
                out = {n: df[n].to_numpy() for n in names}
                yield start, out
                start += len(df)
        except (ValueError, pd.errors.ParserError):
            raise locate_bad_cell(path, spec) from None
        return

    import pyarrow.csv as pcsv

    def convert_options(cols: list[str] | None) -> tuple[list[str], Any]:
        wanted = set(cols) if cols is not None else set(names)
        include = [n for n in names if n == tname or n in wanted]
        types = {n: pa.float64() for n in include}
        if spec.time_kind != "num":
            types[tname] = pa.string()
        opts = pcsv.ConvertOptions(
            column_types=types,
            include_columns=include,
            null_values=["", "NA", "NaN", "nan", "null", "NULL", "-"],
            strings_can_be_null=True,
        )
        return include, opts

    parse_opts = pcsv.ParseOptions(delimiter=spec.layout.delimiter)
    include, conv_opts = convert_options(columns)
    skip = spec.layout.skip_lines
    try:
        for view in line_slices(path, block_bytes * slice_blocks, skip):
            read_opts = pcsv.ReadOptions(
                skip_rows=skip,
                column_names=names,
                block_size=block_bytes,
                encoding="utf8",
                use_threads=True,
            )
            skip = 0
            table = pcsv.read_csv(
                pa.py_buffer(view),
                read_options=read_opts,
                parse_options=parse_opts,
                convert_options=conv_opts,
            )
            for batch in table.to_batches():
                out = {}
                for n, col in zip(include, batch.columns, strict=True):
                    if n == tname and spec.time_kind != "num":
                        out[n] = col  # text time stays an Arrow array (parsed vectorised)
                    else:
                        out[n] = float_values(col)
                yield start, out
                start += batch.num_rows
    except pa.ArrowInvalid:
        raise locate_bad_cell(path, spec) from None
