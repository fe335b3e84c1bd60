"""Open an HDF5 file, build its rate groups and load them when small (``hdf5`` and ``mat73``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ingest.record import RateGroup, ReaderError


def read_groups(
    path: Path,
    collect: Callable[[Any], tuple[list[RateGroup], dict[str, Any]]],
    *,
    header_only: bool,
    load_limit: int,
    corrupt: str,
) -> tuple[list[RateGroup], dict[str, Any]]:
    """Rate groups and metadata that ``collect(h5py_file)`` builds from the file at ``path``.

    Groups holding at most ``load_limit`` values in all are loaded and the file is closed (also
    in header-only mode); larger groups stay lazy and keep the file open. h5py errors become a
    ReaderError ``"<corrupt>: <error>"`` (with the exception's type when it is not one of h5py's
    usual OSError/KeyError/RuntimeError: a damaged object can fail anywhere inside h5py).
    """
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ReaderError(path, f"{corrupt}: {e}") from None
    try:
        groups, meta = collect(f)
        if header_only:
            f.close()
        elif sum((g.n_rows or 0) * (len(g.channels) + 1) for g in groups) <= load_limit:
            groups = [g.load() for g in groups]
            f.close()
    except ReaderError:
        f.close()
        raise
    except (OSError, KeyError, RuntimeError) as e:
        f.close()
        raise ReaderError(path, f"{corrupt}: {' '.join(str(e).split())}") from None
    except Exception as e:  # noqa: BLE001 - damaged objects make h5py fail in many ways
        f.close()
        text = " ".join(str(e).split())
        raise ReaderError(path, f"{corrupt}: {type(e).__name__}: {text}") from None
    return groups, meta
