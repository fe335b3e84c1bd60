"""Damaged files read to a result or to one ReaderError line, never a traceback.

A small sample here (each reader's files, four kinds of damage); benchmarks/reliability.py
runs the same over hundreds of damaged files and through the whole ingest."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.fuzz_files import KINDS, damaged_files, read_outcome, sources
from tests.readers_samples import SHARED_FORMATS


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory: pytest.TempPathFactory) -> list:
    pytest.importorskip("asammdf")
    root = tmp_path_factory.mktemp("fuzz")
    files = sources(root / "src", SHARED_FORMATS)
    return [read_outcome(p, fmt, kind) for p, fmt, kind in damaged_files(files, root / "bad", 4)]


def test_damaged_files_give_a_result_or_one_line(outcomes: list) -> None:
    defects = [f"{o.fmt} {o.kind} {o.path.name}: {o.message[:300]}" for o in outcomes
               if o.status == "defect"]  # fmt: skip
    assert not defects, "\n".join(defects)


def test_the_sample_covers_every_reader_and_kind(outcomes: list) -> None:
    fmts = {o.fmt for o in outcomes}
    assert {"csv", "parquet", "mat", "mat73", "hdf5", "mdf4", "ch10", "dataflash"} <= fmts
    assert {o.kind for o in outcomes} == set(KINDS)
    assert sum(o.status == "error" for o in outcomes) >= len(outcomes) // 4  # damage is seen


def test_each_damage_kind_changes_the_bytes(tmp_path: Path) -> None:
    import numpy as np

    from tests.fuzz_files import damage

    data = bytes(range(256)) * 8
    rng = np.random.default_rng(1)
    for kind in KINDS:
        assert damage(data, kind, rng) != data
