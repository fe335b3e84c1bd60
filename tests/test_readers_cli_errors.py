"""`ftdb ingest` on files a library fails on: the error line alone on stderr (no table, no
library log lines, no warnings, no raw zlib message), exit status 1."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli_run import run_cli
from tests.corrupt_samples import CORRUPT
from tests.ingest_fixtures import AIRCRAFT

pytest.importorskip("asammdf")


@pytest.mark.parametrize(("name", "writer", "fragments"), CORRUPT, ids=[c[0] for c in CORRUPT])
def test_library_failure_is_one_line_alone(
    catalog, tmp_path: Path, capsys, name, writer, fragments
):
    catalog.add_aircraft(AIRCRAFT)
    bad = tmp_path / name
    writer(bad)
    code, out, err = run_cli(capsys, "ingest", str(bad), "--aircraft", AIRCRAFT["name"])
    assert code == 1
    assert out == ""  # no table when every file failed
    (line,) = err.splitlines()
    assert line.startswith(f"error: {bad}")
    for frag in fragments:
        assert frag in line, line
    for noise in ("asammdf -", "Error -", "Traceback", "Warning", "NoneType"):
        assert noise not in line


def test_a_failed_file_beside_an_ingested_one(catalog, tmp_path: Path, capsys, monkeypatch):
    from tests.ingest_fixtures import write_flight

    monkeypatch.setenv("COLUMNS", "250")
    csv, prof, _ = write_flight(tmp_path / "d", duration=1.0)
    bad = tmp_path / "d" / "zz_bad_deflate.mat"
    CORRUPT[0][1](bad)
    code, out, err = run_cli(capsys, "ingest", str(tmp_path / "d"), "--profile", str(prof))
    assert code == 1
    assert "flight.csv" in out and "failed" in out and "corrupt" not in out  # errors: stderr
    (line,) = err.splitlines()
    assert line.startswith(f"error: {bad}, channel 't'")
