"""A .mat file in SIDPAC's layout as an engineer has it: an ``fdata`` matrix with unused (zero)
columns and a ``varlab`` char matrix whose unused rows are blank and whose labels carry ``*``
markers and trailing blanks; the profile maps only the columns it uses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ingest.readers import read
from ingest.record import ReaderError

# label per fdata column ("" = unused column, zeros); SIDPAC-style units, * markers
LABELS = [
    "time (sec)",
    "vt (ft/s) *",
    "alpha (deg)*",
    "",
    "q (deg/s)",
    "",
    "*el (deg)",
    "",
]
N, DT = 300, 0.02


def _write(path: Path) -> dict[str, np.ndarray]:
    import scipy.io as sio

    rng = np.random.default_rng(11)
    t = np.arange(N) * DT
    cols = {
        "time": t,
        "vt": 300.0 + rng.normal(0.0, 0.5, N),
        "alpha": 4.0 + np.sin(2 * t) + rng.normal(0.0, 0.05, N),
        "q": 2.0 * np.cos(2 * t) + rng.normal(0.0, 0.1, N),
        "el": np.where((t > 1.0) & (t < 2.0), -2.0, 0.0),
    }
    fdata = np.zeros((N, len(LABELS)))
    for k, label in enumerate(LABELS):
        if label:
            name = label.strip("* ").split(" ")[0]
            fdata[:, k] = cols[name]
    width = max(len(s) for s in LABELS) + 3
    varlab = np.array([s.ljust(width) for s in LABELS])  # char matrix: blank-padded rows
    sio.savemat(path, {"fdata": fdata, "varlab": varlab, "fs": 50.0})
    return cols


PROFILE = """
name = "sidpac-test"
version = "1"
[channels]
vt = { to = "vtas" }
el = { to = "de", sign = -1 }
"""


@pytest.fixture
def sidpac(tmp_path: Path) -> tuple[Path, dict[str, np.ndarray]]:
    p = tmp_path / "sidpac_flight.mat"
    return p, _write(p)


def test_blank_labels_skipped_and_markers_stripped(sidpac) -> None:
    path, cols = sidpac
    rec = read(path)
    (g,) = rec.groups
    assert {n: c.unit for n, c in g.channels.items()} == {
        "vt": "ft/s",
        "alpha": "deg",
        "q": "deg/s",
        "el": "deg",
    }
    assert rec.metadata["skipped_columns"] == [4, 6, 8]
    np.testing.assert_array_equal(g.channels["alpha"].values, cols["alpha"])
    np.testing.assert_array_equal(g.time, np.round(cols["time"] * 1e9).astype(np.int64))


def test_profile_maps_only_the_columns_it_uses(sidpac, catalog, tmp_path: Path) -> None:
    from ingest.pipeline import ingest_path
    from tests.ingest_fixtures import AIRCRAFT

    path, cols = sidpac
    prof = tmp_path / "sidpac.toml"
    prof.write_text(PROFILE, encoding="utf-8")
    catalog.add_aircraft(AIRCRAFT)
    res = ingest_path(catalog, path, aircraft=AIRCRAFT["name"], profile=prof)
    chans = {c["name"]: c for c in catalog.record_detail(res.record_id)["channel_list"]}
    for name, unit in {"vtas": "m/s", "alpha": "rad", "q": "rad/s", "de": "rad"}.items():
        assert chans[name]["unit"] == unit, name
    assert not any(n == "" or "*" in n for n in chans)
    data = catalog.read_channels(res.record_id, ["vtas", "alpha", "q", "de"])
    v = {k: s.to_numpy() for df in data.values() for k, s in df.items()}
    np.testing.assert_allclose(v["vtas"], cols["vt"] * 0.3048, rtol=1e-12)
    np.testing.assert_allclose(v["alpha"], np.radians(cols["alpha"]), rtol=1e-12)
    np.testing.assert_allclose(v["q"], np.radians(cols["q"]), rtol=1e-12)
    np.testing.assert_allclose(v["de"], -np.radians(cols["el"]), rtol=1e-12, atol=0)


def test_duplicate_labels_still_fail_in_one_line(tmp_path: Path) -> None:
    import scipy.io as sio

    p = tmp_path / "dup.mat"
    labels = ["time (s)", "alpha (deg)", "alpha (deg) *"]
    varlab = np.array([s.ljust(14) for s in labels])
    sio.savemat(p, {"fdata": np.column_stack([np.arange(5.0)] * 3), "varlab": varlab})
    with pytest.raises(ReaderError, match="duplicate channel name") as exc:
        read(p)
    assert exc.value.channel == "alpha" and "\n" not in str(exc.value)


def test_v73_file_in_the_same_layout(tmp_path: Path) -> None:
    import struct

    import h5py

    from tests.readers_samples import MAT73_HEADER

    p = tmp_path / "sidpac73.mat"
    t = np.arange(N) * DT
    fdata = np.zeros((N, len(LABELS)))
    fdata[:, 0], fdata[:, 2] = t, np.sin(t)
    labels = ["time (sec)", "", "alpha (deg) *", *[""] * (len(LABELS) - 3)]
    width = max(len(s) for s in labels) + 2
    with h5py.File(p, "w", userblock_size=512) as f:
        d = f.create_dataset("fdata", data=fdata.T)  # MATLAB order: HDF5 (k, N)
        d.attrs["MATLAB_class"] = np.bytes_("double")
        chars = np.array([[ord(c) for c in s.ljust(width)] for s in labels], dtype=np.uint16)
        v = f.create_dataset("varlab", data=chars.T)
        v.attrs["MATLAB_class"] = np.bytes_("char")
    header = MAT73_HEADER.ljust(116) + b"\0" * 8 + struct.pack("<H", 0x0200) + b"IM"
    with open(p, "r+b") as f:
        f.write(header.ljust(512, b"\0"))
    rec = read(p)
    assert rec.format == "mat73"
    (g,) = rec.groups
    assert {n: c.unit for n, c in g.channels.items()} == {"alpha": "deg"}
    assert rec.metadata["skipped_columns"] == [2, 4, 5, 6, 7, 8]
    np.testing.assert_array_equal(g.channels["alpha"].values, np.sin(t))
