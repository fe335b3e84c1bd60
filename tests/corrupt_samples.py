"""Test helper: files that libraries fail on with messages of their own (zlib's "Error -3",
asammdf's ERROR log lines), each written with the format's own library and then damaged."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _flip(data: bytes, start: int, stop: int) -> bytes:
    out = bytearray(data)
    for k in range(start, stop):
        out[k] ^= 0x5A
    return bytes(out)


def mat_bad_deflate(path: Path) -> None:
    """A compressed (v7) .mat whose first variable's deflate stream is damaged."""
    import scipy.io as sio

    t = np.arange(2000) * 0.01
    sio.savemat(path, {"t": t, "alpha": np.sin(t)}, do_compression=True)
    path.write_bytes(_flip(path.read_bytes(), 300, 340))  # inside variable 't' (at byte 128)


def _mdf(path: Path, compression: int) -> bytes:
    from asammdf import MDF, Signal

    t = np.arange(2000) * 0.01
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.sin(t), t, name="alpha", unit="deg")], acq_name="fast")
    mdf.save(path, compression=compression, overwrite=True)
    mdf.close()
    return path.read_bytes()


def mdf_bad_block(path: Path) -> None:
    """An MDF 4 file whose second channel block (##CN) is overwritten."""
    data = _mdf(path, 2)
    cn = data.index(b"##CN", data.index(b"##CN") + 4)
    path.write_bytes(_flip(data, cn, cn + 4))


def mdf_bad_deflate(path: Path) -> None:
    """An MDF 4 file whose compressed data block (##DZ) has a damaged deflate stream."""
    data = _mdf(path, 2)
    dz = data.index(b"##DZ")
    path.write_bytes(_flip(data, dz + 60, dz + 120))


# name, writer, fragments of the one-line message (after the file name)
CORRUPT = [
    ("bad_deflate.mat", mat_bad_deflate, ("channel 't'", "byte offset 128", "corrupt compressed")),
    ("bad_block.mf4", mdf_bad_block, ("byte offset", "corrupt block (expected ##CN)")),
    ("bad_deflate.mf4", mdf_bad_deflate, ("channel 'alpha'", "corrupt compressed data block")),
]
