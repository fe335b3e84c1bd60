"""Readers fail loudly on data they cannot decode: MDF conversions that cannot be evaluated,
Chapter 10 packets whose data checksum does not match, corrupt time stamps; sidecar profiles
stay among the built-in profiles and the files next to the sidecar."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ingest.readers import ch10, mdf4
from ingest.record import ReaderError
from ingest.sidecar import SidecarError, read_sidecar

T = np.arange(50) / 10.0


def _mdf(path: Path, conversion: dict) -> Path:
    asammdf = pytest.importorskip("asammdf")
    alt = asammdf.Signal(T * 3 + 1, T, name="alt", unit="m", conversion=conversion)
    good = asammdf.Signal(T.copy(), T, name="good", unit="m", conversion={"a": 2.0, "b": 1.0})
    m = asammdf.MDF(version="4.10")
    m.append([alt, good])
    m.save(path, overwrite=True)
    return path


def _values(path: Path) -> dict[str, np.ndarray]:
    rec = mdf4.read(path).load()
    return {n: np.asarray(c.values) for g in rec.groups for n, c in g.channels.items()}


@pytest.mark.parametrize("formula", ["X*foo(2)", "X + Y", "X*(2"])
def test_mdf_formula_that_cannot_be_evaluated_is_an_error(tmp_path: Path, formula: str) -> None:
    p = _mdf(tmp_path / "f.mf4", {"formula": formula})
    with pytest.raises(ReaderError) as e:
        mdf4.read(p)
    text = str(e.value)
    assert "f.mf4" in text and "'alt'" in text and "cannot be evaluated" in text
    assert "\n" not in text


def test_mdf_formula_returned_raw_by_the_library_is_an_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without sympy asammdf hands back the raw values of a formula numexpr cannot parse."""
    from asammdf.blocks import v4_blocks

    p = _mdf(tmp_path / "g.mf4", {"formula": "X*foo(2)"})
    monkeypatch.setattr(v4_blocks, "lambdify", None)
    with pytest.raises(ReaderError, match=r"'alt'.*was not evaluated"):
        mdf4.read(p)


def test_mdf_valid_conversions_still_read(tmp_path: Path) -> None:
    p = _mdf(tmp_path / "ok.mf4", {"formula": "X * 2 + 1"})
    v = _values(p)
    np.testing.assert_allclose(v["alt"], (T * 3 + 1) * 2 + 1)
    np.testing.assert_allclose(v["good"], T * 2 + 1)
    ident = _mdf(tmp_path / "id.mf4", {"formula": "X"})
    np.testing.assert_allclose(_values(ident)["alt"], T * 3 + 1)


def test_mdf_unknown_conversion_type_is_an_error(tmp_path: Path) -> None:
    """A CC block whose cc_type no MDF 4 version defines (patched in the file's bytes)."""
    p = _mdf(tmp_path / "u.mf4", {"formula": "X * 2"})
    raw = bytearray(p.read_bytes())
    at = raw.find(b"##CC")
    links = int.from_bytes(raw[at + 16 : at + 24], "little")
    raw[at + 24 + 8 * links] = 42  # cc_type
    p.write_bytes(bytes(raw))
    with pytest.raises(ReaderError, match=r"conversion block the library could not load"):
        _values(p)


def _packet(body: bytes, kind: int) -> bytes:
    size = {1: 1, 2: 2, 3: 4}[kind]
    dtype = {1: "<u1", 2: "<u2", 3: "<u4"}[kind]
    padded = body + b"\0" * (-len(body) % size)
    total = int(np.frombuffer(padded, dtype=dtype).sum(dtype=np.uint64)) % (1 << (8 * size))
    return bytes(24) + padded + total.to_bytes(size, "little")


@pytest.mark.parametrize("kind", [1, 2, 3])
def test_ch10_data_checksum(kind: int) -> None:
    body = bytes(range(256)) * 3 + b"\xff\xfe"
    good = _packet(body, kind)
    assert ch10.data_checksum_ok(good, kind, secondary_header=False)
    bad = bytearray(good)
    bad[40] ^= 0x10
    assert not ch10.data_checksum_ok(bytes(bad), kind, secondary_header=False)
    assert ch10.data_checksum_ok(bytes(bad), 0, secondary_header=False)  # no checksum: no test


def test_ch10_flipped_payload_byte_is_reported(shared_formats: Path, tmp_path: Path) -> None:
    """One byte flipped inside a 1553 packet's data of a file written by another tool."""
    from chapter10 import C10

    src = shared_formats / "ch10" / "sample.c10"
    data = bytearray(src.read_bytes())
    offset, target = 0, None
    for pk in C10(str(src)):
        if type(pk).__name__ == "MS1553F1" and pk.data_checksum:
            target = offset
            break
        offset += pk.packet_length
    assert target is not None
    data[target + 24 + 12] ^= 0x01  # a data word after the channel-specific word
    bad = tmp_path / "bad.c10"
    bad.write_bytes(bytes(data))
    with pytest.raises(ReaderError) as e:
        ch10.read(bad).load()
    assert "data checksum mismatch" in str(e.value)
    assert e.value.offset == target


def test_ch10_time_stamp_beyond_63_bits_is_an_error(tmp_path: Path) -> None:
    p = tmp_path / "x.c10"
    with pytest.raises(ReaderError, match="corrupt time stamp in channel 3"):
        ch10._stamps(p, [1, 2, 1 << 63], "channel 3")
    assert ch10._stamps(p, [1, 2], "channel 3").dtype == np.int64


def _sidecar(folder: Path, profile: object) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "f.flight.json"
    p.write_text(json.dumps({"aircraft": "X", "profile": profile}))
    return p


def test_sidecar_profile_outside_its_folder_is_refused_without_looking(tmp_path: Path) -> None:
    outside = tmp_path / "secret.toml"
    outside.write_text("name = 'secret'\n")
    folder = tmp_path / "upload"
    messages = []
    for ref in (str(outside), str(tmp_path / "missing.toml"), "../secret.toml", "../none.toml"):
        with pytest.raises(SidecarError) as e:
            read_sidecar(_sidecar(folder, ref))
        messages.append(str(e.value).replace(ref, "REF"))
    assert len(set(messages)) == 1, messages  # same words whether the file exists or not
    assert "outside the sidecar's folder" in messages[0]


def test_sidecar_profile_next_to_it_or_builtin(tmp_path: Path) -> None:
    folder = tmp_path / "flights"
    (folder / "profiles").mkdir(parents=True)
    (folder / "profiles" / "mine.toml").write_text("name = 'mine'\n")
    assert read_sidecar(_sidecar(folder, "profiles/mine.toml")).profile == str(
        (folder / "profiles" / "mine.toml").resolve()
    )
    assert read_sidecar(_sidecar(folder, "px4")).profile == "px4"
    with pytest.raises(SidecarError, match="neither a built-in profile nor a file"):
        read_sidecar(_sidecar(folder, "nothere.toml"))
    with pytest.raises(SidecarError, match="must be a profile name"):
        read_sidecar(_sidecar(folder, 3))
