"""Magic-byte signatures of every format, needing no optional package.

Readers use these in ``can_read``; the registry uses them to name a missing package.
"""

from __future__ import annotations

from collections.abc import Callable
from os import PathLike

from ingest.readers._common import read_head

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
MAT_HEADER_LEN = 128


def is_mdf(path: str | PathLike[str]) -> bool:
    """ASAM MDF 3/4: identification block ``"MDF     "`` or ``"UnFinMF "`` at byte 0."""
    head = read_head(path, 16)
    return len(head) >= 16 and head[:8] in (b"MDF     ", b"UnFinMF ") and head[8:9] in b"34"


def is_ulog(path: str | PathLike[str]) -> bool:
    """PX4 ULog: ``"ULog"`` then ``01 12 35`` at byte 0."""
    return read_head(path, 7) == b"ULog\x01\x12\x35"


def is_dataflash(path: str | PathLike[str]) -> bool:
    """ArduPilot DataFlash: ``A3 95 80`` (the head of an FMT record) and a sane length byte."""
    head = read_head(path, 8)
    return len(head) >= 8 and head[:3] == b"\xa3\x95\x80" and head[4] > 3


def is_ch10(path: str | PathLike[str]) -> bool:
    """IRIG 106 Chapter 10: packet sync ``0xEB25`` (little-endian) and a sane first header."""
    return is_ch10_header(read_head(path, 24))


def is_ch10_header(head: bytes) -> bool:
    """True for a 24-byte Chapter 10 packet header with sync, sane lengths and checksum."""
    if len(head) < 24 or head[:2] != b"\x25\xeb":
        return False
    packet_length = int.from_bytes(head[4:8], "little")
    data_length = int.from_bytes(head[8:12], "little")
    if packet_length < 24 or data_length > packet_length:
        return False
    words = [int.from_bytes(head[i : i + 2], "little") for i in range(0, 22, 2)]
    return (sum(words) & 0xFFFF) == int.from_bytes(head[22:24], "little")


def is_parquet(path: str | PathLike[str]) -> bool:
    """Apache Parquet: ``"PAR1"`` at the start (and, checked by the reader, at the end)."""
    return read_head(path, 4) == b"PAR1"


def mat_version(path: str | PathLike[str]) -> str | None:
    """``"5"`` or ``"7.3"`` for a MATLAB MAT-file header, else ``None``."""
    head = read_head(path, MAT_HEADER_LEN)
    if len(head) < MAT_HEADER_LEN or not head.startswith(b"MATLAB "):
        return None
    if head[126:128] not in (b"IM", b"MI"):
        return None
    if head.startswith(b"MATLAB 7.3 MAT-file"):
        return "7.3"
    if head.startswith(b"MATLAB 5.0 MAT-file"):
        version = int.from_bytes(head[124:126], "little" if head[126:128] == b"IM" else "big")
        return "7.3" if version == 0x0200 else "5"
    return None


def is_mat73(path: str | PathLike[str]) -> bool:
    """MATLAB v7.3: MAT-file header with version 7.3 and the HDF5 signature at byte 512."""
    return mat_version(path) == "7.3" and read_head(path, 8, 512) == HDF5_SIGNATURE


def is_mat5(path: str | PathLike[str]) -> bool:
    """MATLAB v5/v7 (Level 5 MAT-file): 128-byte header with the ``IM``/``MI`` endian mark."""
    return mat_version(path) == "5"


def is_hdf5(path: str | PathLike[str]) -> bool:
    """HDF5: signature at byte 0, 512, 1024, 2048, ... (user block sizes)."""
    offset = 0
    while offset <= 1 << 20:
        head = read_head(path, 8, offset)
        if len(head) < 8:
            return False
        if head == HDF5_SIGNATURE:
            return True
        offset = 512 if offset == 0 else offset * 2
    return False


SIGNATURES: dict[str, Callable[[str | PathLike[str]], bool]] = {
    "mdf4": is_mdf,
    "ulog": is_ulog,
    "ch10": is_ch10,
    "dataflash": is_dataflash,
    "parquet": is_parquet,
    "mat73": is_mat73,
    "mat": is_mat5,
    "hdf5": is_hdf5,
}
