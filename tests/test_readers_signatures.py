"""Detection screens by magic bytes before it imports a reader: same answers, fewer imports."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from ingest.readers import _magic, registry
from tests import readers_samples as rs

REPO = Path(__file__).resolve().parents[1]


def _files(folder: Path) -> list[Path]:
    files = [p for p, _fmt, _ in rs.write_all(folder).values()]
    rng = np.random.default_rng(1)
    for name, data in {
        "noise.bin": rng.integers(0, 256, 4096, dtype=np.uint8).tobytes(),
        "par1_head_only.parquet": b"PAR1" + bytes(64),
        "hdf5_sig.h5": _magic.HDF5_SIGNATURE + bytes(600),
        "prose.txt": b"The pilot trimmed the aircraft and applied a doublet.\n" * 5,
    }.items():
        (folder / name).write_bytes(data)
        files.append(folder / name)
    if rs.SHARED_FORMATS.is_dir():
        shared = (rs.SHARED_FORMATS / rel for rel in rs.SHARED)
        files += [p for p in shared if p.is_file()]
    return files


def test_can_read_implies_signature_and_detection_is_unchanged(tmp_path: Path) -> None:
    for path in _files(tmp_path):
        for name, check in _magic.SIGNATURES.items():
            if registry.available(name) and registry.get_reader(name).can_read(path):
                assert check(path), (name, path.name)
        # the answer of asking every reader in order, as detect did before the screen
        full = next(
            (n for n in registry.DETECTION_ORDER
             if registry.available(n) and registry.get_reader(n).can_read(path)),
            None,
        )  # fmt: skip
        try:
            got = registry.detect(path)
        except Exception:  # noqa: BLE001 - unknown format or missing package
            got = None
        assert got == full, path.name


def test_detecting_a_csv_imports_no_binary_reader(tmp_path: Path) -> None:
    csv = tmp_path / "a.csv"
    rs.write_csv(csv)
    code = (
        "import sys, json\nfrom ingest.readers import registry\n"
        f"assert registry.detect({str(csv)!r}) == 'csv'\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('ingest.readers.'))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
    )
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    readers = {module for _pkg, module in registry.READERS.values()}
    assert loaded & readers == {"ingest.readers.text"}, loaded & readers
