"""Reader registry: names, the optional package each needs, explicit detection order.

``READERS`` maps a format name to ``(package, module)``. Modules are imported lazily, only when
a file is detected or read; whether a package is installed is checked with
``importlib.util.find_spec`` without importing it. ``DETECTION_ORDER`` is the order in which
``detect`` asks each reader's ``can_read`` (after its magic bytes, ``_magic.SIGNATURES``,
which need no import): specific magic bytes first (MATLAB v7.3 before
HDF5, since a v7.3 ``.mat`` file is an HDF5 file), text last. ``--format`` (a name) always
overrides detection: ``read(path, format="csv")``. While a reader reads or streams, the
format libraries' log records and Python warnings are collected instead of printed; those
of ``read`` are appended to ``metadata["warnings"]``.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Iterator
from dataclasses import replace
from functools import cache
from os import PathLike
from pathlib import Path
from types import ModuleType
from typing import Any

from ingest.readers._common import library_messages
from ingest.record import (
    Chunk,
    ChunkLoader,
    MissingPackageError,
    ReaderError,
    RecordData,
    UnknownFormatError,
)

__all__ = [
    "DETECTION_ORDER",
    "READERS",
    "available",
    "detect",
    "get_reader",
    "read",
]

# name: (optional package needed, module path). Package None = only the base dependencies.
READERS: dict[str, tuple[str | None, str]] = {
    "mdf4": ("asammdf", "ingest.readers.mdf4"),
    "ulog": ("pyulog", "ingest.readers.ulog"),
    "ch10": ("chapter10", "ingest.readers.ch10"),
    "dataflash": ("pymavlink", "ingest.readers.dataflash"),
    "parquet": ("pyarrow", "ingest.readers.parquet"),
    "mat73": ("h5py", "ingest.readers.mat73"),
    "mat": ("scipy", "ingest.readers.mat"),
    "hdf5": ("h5py", "ingest.readers.hdf5"),
    "csv": ("pyarrow", "ingest.readers.text"),
}

# Loggers of the format libraries: their records are collected, never printed (see read()).
LIBRARY_LOGGERS = ("asammdf", "pyulog", "chapter10", "pymavlink", "h5py", "scipy")

# Pip names of packages whose import name differs.
PIP_NAMES: dict[str, str] = {"chapter10": "pychapter10"}

DETECTION_ORDER: tuple[str, ...] = (
    "mdf4",
    "ulog",
    "ch10",
    "dataflash",
    "parquet",
    "mat73",  # before hdf5: a v7.3 .mat is an HDF5 file with a MATLAB header
    "mat",
    "hdf5",
    "csv",  # text last: the weakest signature
)


@cache
def available(name: str) -> bool:
    """True when the package that reader ``name`` needs is installed (no import)."""
    package, _ = _entry(name)
    if package is None:
        return True
    try:
        return importlib.util.find_spec(package) is not None
    except (ImportError, ValueError):
        return False


def _entry(name: str) -> tuple[str | None, str]:
    try:
        return READERS[name]
    except KeyError:
        known = ", ".join(sorted(READERS))
        raise KeyError(f"unknown format {name!r} (known: {known})") from None


def get_reader(name: str, path: str | PathLike[str] | None = None) -> ModuleType:
    """The reader module for format ``name`` (imported on first use).

    Raises KeyError for an unknown name and MissingPackageError (naming the package) when the
    package it needs is not installed.
    """
    package, module = _entry(name)
    if not available(name):
        pip = PIP_NAMES.get(package or "", package or "")
        raise MissingPackageError(path if path is not None else "<no file>", name, pip)
    return importlib.import_module(module)


def _magic_only_checks() -> dict[str, Any]:
    # Cheap signature checks used when a reader's package is missing, so that the error can
    # name the package that would read the file (xarray's "install X to read this" pattern).
    from ingest.readers import _magic

    return _magic.SIGNATURES


def _may_be(check: Any, path: Path) -> bool:
    """False when the magic-byte ``check`` (None: no signature) rules the file out. Every
    reader's ``can_read`` accepts only files its signature accepts, so screening with the
    signature first changes no answer and spares importing the readers that cannot match
    (a CSV was checked by importing all eight binary readers, ~0.03 s CPU)."""
    if check is None:
        return True
    try:
        return bool(check(path))
    except Exception:  # noqa: BLE001 - let the reader's can_read (which never raises) decide
        return True


def detect(path: str | PathLike[str]) -> str:
    """Name of the first reader (in DETECTION_ORDER) whose ``can_read`` accepts the file.

    Raises ReaderError for a missing or empty file, MissingPackageError when the file looks
    like a format whose package is not installed, UnknownFormatError otherwise.
    """
    p = Path(path)
    if not p.is_file():
        raise ReaderError(p, "file does not exist" if not p.exists() else "not a regular file")
    if p.stat().st_size == 0:
        raise ReaderError(p, "empty file", offset=0)
    missing: list[str] = []
    signatures = _magic_only_checks()
    for name in DETECTION_ORDER:
        if not available(name):
            missing.append(name)
            continue
        if not _may_be(signatures.get(name), p):
            continue  # its magic bytes are absent: the reader module is not imported
        if get_reader(name).can_read(p):
            return name
    for name in missing:
        check = signatures.get(name)
        if check is not None and check(p):
            package = READERS[name][0] or ""
            raise MissingPackageError(p, name, PIP_NAMES.get(package, package))
    raise UnknownFormatError(
        p, f"no reader recognises this file (formats: {', '.join(DETECTION_ORDER)})"
    )


def read(
    path: str | PathLike[str],
    *,
    format: str | None = None,  # noqa: A002 - mirrors the CLI option --format
    profile: Any = None,
    header_only: bool = False,
) -> RecordData:
    """Read ``path`` with the reader ``format`` (detected when ``None``)."""
    name = format if format is not None else detect(path)
    reader = get_reader(name, path)
    with library_messages(*LIBRARY_LOGGERS) as noise:
        rec = reader.read(path, profile=profile, header_only=header_only)
    groups = [g if g.loader is None else replace(g, loader=_quiet(g.loader)) for g in rec.groups]
    meta = dict(rec.metadata)
    if noise:
        meta["warnings"] = [*meta.get("warnings", []), *dict.fromkeys(noise)]
    return replace(rec, groups=groups, metadata=meta)


def _quiet(loader: ChunkLoader) -> ChunkLoader:
    """``loader`` with library log lines and warnings kept off stderr while it streams."""

    def load(max_rows: int) -> Iterator[Chunk]:
        it = loader(max_rows)
        while True:
            with library_messages(*LIBRARY_LOGGERS):
                chunk = next(it, None)
            if chunk is None:
                return
            yield chunk

    return load
