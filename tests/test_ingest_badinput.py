"""Bad-input corpus: each file fails with ONE line naming the file and the channel, row or
byte offset, and leaves catalog and store exactly as they were."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from app.cli import main
from ingest.pipeline import IngestError, ingest_path
from tests.corrupt_samples import CORRUPT
from tests.ingest_fixtures import snapshot, write_flight

GOOD = "time,q,de\ns,rad/s,rad\n0,0.01,0.001\n0.01,0.02,0.002\n0.02,0.03,0.003\n"


def _parquet_truncated(p: Path) -> None:
    tab = pa.table({"time": [0.0, 0.01, 0.02] * 100, "q": [0.1, 0.2, 0.3] * 100})
    pq.write_table(tab, p)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def _text(content: str) -> Callable[[Path], None]:
    return lambda p: p.write_text(content, encoding="utf-8")


def _bytes(content: bytes) -> Callable[[Path], None]:
    return lambda p: p.write_bytes(content)


# name, writer, profile (TOML text or None), expected fragments of the one-line message
CORPUS: list[tuple[str, Callable[[Path], None], str | None, tuple[str, ...]]] = [
    ("truncated.csv", _text(GOOD + "0.03,0.04"), None, ("row 6", "expected 3 fields")),
    ("truncated.parquet", _parquet_truncated, None, ("no reader recognises",)),
    ("corrupt.bin", _bytes(bytes(range(256)) * 20), None, ("no reader recognises",)),
    (
        "wrong_delimiter.csv",
        _text("time,q,de\ns,rad/s,rad\n0;0.01;0.001\n0.01;0.02;0.002\n"),
        None,
        ("no reader recognises",),
    ),
    ("no_time.csv", _text("q,de\nrad/s,rad\n0.01,0.001\n0.02,0.002\n"), None, ("no time column",)),
    (
        "backwards.csv",
        _text("time,q\ns,rad/s\n0,1\n0.02,1\n0.01,1\n"),
        None,
        ("channel 'time'", "row 5", "non-monotonic time"),
    ),
    (
        "duplicate.csv",
        _text("time,q,q\ns,rad/s,rad/s\n0,1,2\n0.01,1,2\n"),
        None,
        ("channel 'q'", "duplicate channel name"),
    ),
    (
        "text_in_numbers.csv",
        _text("time,q,de\ns,rad/s,rad\n0,0.1,0.2\n0.01,fast,0.2\n"),
        None,
        ("channel 'q'", "row 4", "text in numeric column"),
    ),
    (
        "unknown_unit.csv",
        _text("time,q,de\ns,blorps,rad\n0,0.1,0.2\n0.01,0.1,0.2\n"),
        None,
        ("channel 'q'", "unknown unit 'blorps'"),
    ),
    (
        "wrong_dimension.csv",
        _text("time,q,de\ns,m,rad\n0,0.1,0.2\n0.01,0.1,0.2\n"),
        None,
        ("channel 'q'", "cannot be converted"),
    ),
    ("empty.csv", _text(""), None, ("byte offset 0", "empty file")),
    (
        "absent_channels.csv",
        _text(GOOD),
        'name = "p"\nversion = "1"\n[channels]\nQ_RATE = "q"\nELEV = "de"\n',
        ("channel 'Q_RATE'", "absent from the file", "Q_RATE, ELEV"),
    ),
    (
        "bad_profile.csv",
        _text(GOOD),
        'name = "p"\nversion = "1"\n[channels]\nq = "not_a_channel"\n',
        ("is not a canonical channel",),
    ),
]


# library failures (zlib, asammdf) in one line of our own (tests/corrupt_samples.py)
CORPUS += [(name, writer, None, fragments) for name, writer, fragments in CORRUPT]


@pytest.mark.parametrize(
    ("name", "writer", "profile", "fragments"), CORPUS, ids=[c[0] for c in CORPUS]
)
def test_bad_input_one_line_and_nothing_written(
    catalog, tmp_path: Path, name, writer, profile, fragments
) -> None:
    # a good record first, so "unchanged" means more than "still empty"
    csv, prof, _ = write_flight(tmp_path / "ok", duration=1.0)
    assert ingest_path(catalog, csv, profile=prof).status == "ingested"
    _fails_in_one_line_writing_nothing(catalog, tmp_path, name, writer, profile, fragments)


def _fails_in_one_line_writing_nothing(catalog, tmp_path: Path, name, writer, profile, fragments):
    bad = tmp_path / name
    writer(bad)
    prof_path = None
    if profile is not None:
        prof_path = tmp_path / "bad_profile.toml"
        prof_path.write_text(profile, encoding="utf-8")
    before = snapshot(catalog)
    with pytest.raises(IngestError) as info:
        ingest_path(catalog, bad, profile=prof_path)
    msg = str(info.value)
    assert "\n" not in msg
    assert str(bad) in msg
    for frag in fragments:
        assert frag in msg, msg
    assert snapshot(catalog) == before


STREAMED = [c for c in CORPUS if c[0].endswith(".csv") and c[0] != "empty.csv"]


@pytest.mark.parametrize(
    ("name", "writer", "profile", "fragments"), STREAMED, ids=[c[0] for c in STREAMED]
)
def test_bad_input_in_a_streamed_text_file(
    catalog, tmp_path: Path, monkeypatch, name, writer, profile, fragments
) -> None:
    """The text corpus again with the large-file path (groups planned from the first row, the
    file parsed while its base group streams): same messages, nothing written."""
    from ingest.readers import text

    csv, prof, _ = write_flight(tmp_path / "ok", duration=1.0)
    assert ingest_path(catalog, csv, profile=prof).status == "ingested"
    monkeypatch.setattr(text, "LOAD_LIMIT_BYTES", 0)
    monkeypatch.setattr(text, "HEAD_ROWS", 1)
    monkeypatch.setattr(text, "BLOCK_BYTES", 32)  # a parse slice per line or two
    monkeypatch.setattr(text, "SLICE_BLOCKS", 1)
    _fails_in_one_line_writing_nothing(catalog, tmp_path, name, writer, profile, fragments)


def test_cli_bad_input_exit_code_and_one_line(catalog, tmp_path: Path, capsys) -> None:
    bad = tmp_path / "text_in_numbers.csv"
    bad.write_text("time,q,de\ns,rad/s,rad\n0,0.1,0.2\n0.01,fast,0.2\n", encoding="utf-8")
    before = snapshot(catalog)
    with pytest.raises(SystemExit) as info:
        main(["ingest", str(bad), "--json"])
    assert info.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "channel 'q', row 4" in json.loads(err[0])["error"]  # --json: a JSON error line
    assert snapshot(catalog) == before
