"""Control sign conventions: a file recorded in the opposite convention ingests to the same
canonical controls as one recorded in the canonical convention; bad values are one line.

Truth: a known deflection history (deg in the file, rad stored); exact up to the CSV digits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ftdb.catalog import RequestError
from ftdb.models import Record
from ftdb.vocab import sign_convention
from ingest.pipeline import IngestError, ingest_path
from ingest.profiles import ProfileError, load_profile

GEOM = {"s": 16.2, "b": 11.0, "cbar": 1.5}
OPPOSITE = {
    "elevator": "trailing_edge_up_positive",
    "aileron": "left_trailing_edge_down_positive",
    "rudder": "te_right_positive",  # the short spelling the demo fleet uses
}
CANONICAL = {
    "elevator": "te_down_positive",
    "aileron": "right_trailing_edge_down_positive",
    "rudder": "trailing_edge_left_positive",
}
PROFILE = """name = "signs"
version = "1"
[time]
channel = "TIME"
format = "s"
[channels]
ELEV = { to = "de", unit = "deg" }
AIL = { to = "da", unit = "deg" }
RUD = { to = "dr", unit = "deg" }
"""


def _truth() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    t = np.arange(0.0, 4.0, 0.02)
    return t, {
        "de": -2.0 + 3.0 * np.sin(2.0 * t),
        "da": 4.0 * np.sign(np.sin(1.3 * t)),
        "dr": 1.5 * np.cos(0.7 * t),
    }


def _csv(path: Path, factor: float) -> Path:
    t, deg = _truth()
    rows = ["TIME,ELEV,AIL,RUD", "s,deg,deg,deg"]
    rows += [
        f"{ti:.3f},{factor * a:.6f},{factor * b:.6f},{factor * c:.6f}"
        for ti, a, b, c in zip(t, deg["de"], deg["da"], deg["dr"], strict=True)
    ]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


@pytest.fixture
def two_aircraft(catalog, tmp_path: Path):
    catalog.add_aircraft({"name": "canon", "geometry": GEOM, "sign_convention": CANONICAL})
    catalog.add_aircraft({"name": "flipped", "geometry": GEOM, "sign_convention": OPPOSITE})
    prof = tmp_path / "signs.toml"
    prof.write_text(PROFILE, encoding="utf-8")
    return prof


def _controls(catalog, record_id: int) -> dict[str, np.ndarray]:
    (df,) = catalog.read_channels(record_id, ["de", "da", "dr"]).values()
    return {c: df[c].to_numpy() for c in ("de", "da", "dr")}


def test_opposite_convention_ingests_to_the_canonical_sign(catalog, two_aircraft, tmp_path):
    a = ingest_path(catalog, _csv(tmp_path / "a.csv", 1.0), aircraft="canon", profile=two_aircraft)
    b = ingest_path(
        catalog, _csv(tmp_path / "b.csv", -1.0), aircraft="flipped", profile=two_aircraft
    )
    _, deg = _truth()
    ca, cb = _controls(catalog, a.record_id), _controls(catalog, b.record_id)
    for ch in ("de", "da", "dr"):
        np.testing.assert_allclose(ca[ch], np.deg2rad(deg[ch]), atol=1e-8, err_msg=ch)
        np.testing.assert_allclose(cb[ch], ca[ch], atol=1e-12, err_msg=ch)
    with catalog.session() as s:
        signs = s.get(Record, b.record_id).meta["sign_convention"]
    assert signs["de"] == {
        "surface": "elevator",
        "convention": "trailing_edge_up_positive",
        "from": "aircraft",
        "factor": -1.0,
    }
    assert signs["dr"]["convention"] == "trailing_edge_right_positive"


def test_profile_convention_wins_and_a_double_flip_is_refused(catalog, two_aircraft, tmp_path):
    text = PROFILE.replace("[time]", '[sign_convention]\nelevator = "te_up_positive"\n[time]')
    prof = tmp_path / "own.toml"
    prof.write_text(text, encoding="utf-8")
    csv = _csv(tmp_path / "c.csv", 1.0)
    res = ingest_path(catalog, csv, aircraft="canon", profile=prof)
    _, deg = _truth()
    got = _controls(catalog, res.record_id)
    np.testing.assert_allclose(got["de"], -np.deg2rad(deg["de"]), atol=1e-8)  # profile's
    np.testing.assert_allclose(got["da"], np.deg2rad(deg["da"]), atol=1e-8)  # aircraft's
    double = tmp_path / "double.toml"
    double.write_text(PROFILE.replace('unit = "deg" }', 'unit = "deg", sign = -1 }', 1))
    with pytest.raises(IngestError) as exc:
        ingest_path(catalog, _csv(tmp_path / "d.csv", -1.0), aircraft="flipped", profile=double)
    msg = str(exc.value)
    assert "d.csv" in msg and "'ELEV'" in msg and "keep one" in msg and "\n" not in msg


def test_invalid_values_are_one_line_naming_file_and_key(catalog, tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "bad"\n[geometry]\ns = 1.0\nb = 1.0\ncbar = 1.0\n'
        '[sign_convention]\nelevator = "nose_up_positive"\n',
        encoding="utf-8",
    )
    with pytest.raises(RequestError) as exc:
        catalog.add_aircraft_file(bad)
    msg = str(exc.value)
    assert "bad.toml" in msg and "sign_convention.elevator" in msg and "\n" not in msg
    assert "trailing_edge_down_positive" in msg  # says what is allowed
    heavy = tmp_path / "heavy.toml"
    heavy.write_text(
        'name = "heavy"\n[geometry]\ns = 1.0\nb = 1.0\ncbar = 1.0\n'
        '[[configurations]]\nname = "clean"\nmass = "1100 kg"\n',
        encoding="utf-8",
    )
    with pytest.raises(RequestError, match=r"heavy.toml: .*mass: must be a number in kg"):
        catalog.add_aircraft_file(heavy)
    prof = tmp_path / "p.toml"
    prof.write_text(PROFILE + '[sign_convention]\nrudder = "left"\n', encoding="utf-8")
    with pytest.raises(ProfileError) as pexc:
        load_profile(prof)
    assert "p.toml" in str(pexc.value) and "sign_convention.rudder" in str(pexc.value)


def test_vocabulary_and_demo_profiles() -> None:
    assert sign_convention("elevator", "te_up_positive") == ("trailing_edge_up_positive", -1.0)
    assert sign_convention("aileron", "left_trailing_edge_up_positive")[1] == 1.0
    with pytest.raises(ValueError, match="rudder = 1"):
        sign_convention("rudder", 1)
    jet = load_profile("ftdb-jet")
    assert jet.sign_convention["elevator"] == "trailing_edge_up_positive"
    assert all(m.sign == 1.0 for m in jet.channels.values())  # converted once, by the table
