"""The report renderer on a hand-made snapshot: every user text escaped wherever it appears,
figure JSON safe inside <script>, the ratio figure's numbers, empty sections said so."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest

from app.report import figures, html

EVIL = '</script><script>alert(1)</script>&amp;<b onmouseover="x">'


def snapshot(text: str = EVIL) -> dict:
    est = [
        {"run_id": 3, "estimate_id": 10, "kind": "derivatives", "axis": "longitudinal",
         "parameter": "Cma", "value": -0.66, "std_error": 0.011, "unit": "1/rad",
         "predicted": -0.6, "z": -5.45, "maneuver_id": 7, "review": text},
        {"run_id": 3, "estimate_id": 11, "kind": "derivatives", "axis": "longitudinal",
         "parameter": "Cm0", "value": 0.01, "std_error": 0.001, "unit": "1",
         "predicted": 0.0, "z": 10.0, "maneuver_id": 7, "review": ""},
        {"run_id": 4, "estimate_id": 12, "kind": "derivatives", "axis": "lateral-directional",
         "parameter": "Cnb", "value": 0.12, "std_error": None, "unit": "1/rad",
         "predicted": 0.1, "z": None, "maneuver_id": 8, "review": ""},
    ]  # fmt: skip
    return {
        "kind": "flight", "name": text, "title": f"Flight {text}",
        "generated_at": "2026-01-01T00:00:00+00:00", "ftdb_version": "0", "user": text,
        "aircraft": [{"id": 1, "name": text, "type": text, "registration": text,
                      "hq_class": "IV"}],
        "flights": [{"id": 1, "sortie": text, "aircraft": text, "date": "2026-01-01",
                     "crew": text, "notes": text, "configurations": [text], "duration_s": 600.0,
                     "records": 1}],
        "maneuvers": [{"id": 7, "flight": text, "name": text, "type": text, "axis": "pitch",
                       "t_start": 1.0, "t_end": 9.0, "mach": 0.5, "altitude": 3000.0,
                       "vcas": 120.0, "quality": 0.9, "quality_flags": [text],
                       "configuration": text, "test_point": text, "notes": text}],
        "checks": {"counts": [{"name": text, "verdict": "warn", "n": 2}],
                   "items": [{"id": 1, "record": text, "maneuver_id": 7, "name": text,
                              "channel": text, "verdict": "warn", "message": text,
                              "figures": {text: text, "n": 2.0}}]},
        "runs": [{"id": 3, "kind": "derivatives", "method": "oe", "model": text,
                  "status": "done", "error": text, "aircraft_id": 1, "maneuvers": [7],
                  "review": text, "created_by": text, "started_at": None}],
        "estimates": est,
        "polars": [],
        "coverage": [{"campaign": text, "summary": {"planned": 1, "flown": 0, "accepted": 0,
                                                     "repeat": 0},
                      "rows": [{"test_point_id": 1, "campaign": text, "aircraft": text,
                                "name": text, "maneuver_type": text, "altitude": 3000.0,
                                "mach": 0.5, "vcas": None, "configuration": None,
                                "input_design_id": None, "maneuvers": [], "best_quality": None,
                                "runs": [], "status": "planned"}]}],
        "handling": [{"run_id": 3, "model": text, "hq_class": text, "category": text,
                      "mode": text, "omega_n": 2.0, "zeta": 0.5, "time_constant": None,
                      "levels": {text: 1}, "cap": None}],
        "reviews": [{"id": 1, "verdict": "accepted", "applies_to": text, "comment": text,
                     "reviewer": text, "created_at": "2026-01-01T00:00:00", "run_id": 3}],
    }  # fmt: skip


def _own(page: str) -> str:
    return re.sub(r'<script id="plotly-js">.*?</script>', "", page, flags=re.S)


def test_every_user_text_is_escaped() -> None:
    page = _own(html.render(snapshot()))
    assert EVIL not in page and "<b " not in page and "alert(1)</script>" not in page
    # the text is there, as text: once per field that shows it (plus figure JSON, escaped)
    assert page.count(html.esc(EVIL)) >= 25
    # the only <script> elements are the figure specs and the drawing code
    tags = re.findall(r"<script[^>]*>", page)
    assert all(t == "<script>" or t.startswith('<script type="application/json"') for t in tags)
    for m in re.finditer(r'<script type="application/json" id="spec-\d+">(.*?)</script>', page,
                         flags=re.S):  # fmt: skip
        assert "<" not in m.group(1) and "&" not in m.group(1)
        assert json.loads(m.group(1))["layout"]  # still valid JSON


def test_sections_in_order_and_empty_ones_say_so() -> None:
    page = _own(html.render(snapshot("plain")))
    places = [page.index(f'<h2 id="{key}">{heading}</h2>') for key, heading in html.SECTIONS]
    assert places == sorted(places)
    assert "No drag polars (ftdb analyze polar)." in page
    assert "1 maneuvers." in page
    assert f'<td class="n">{html.VALUE_FMT.format(-0.66)}</td>' in page  # -0.66
    assert f'<td class="n">{html.SE_FMT.format(0.011)}</td>' in page


def _array(value: object) -> list[float]:
    """A Plotly JSON array: a list, or plotly's typed array (base64 ``bdata``)."""
    if isinstance(value, dict):
        raw = base64.b64decode(value["bdata"])
        return np.frombuffer(raw, dtype=np.dtype(value["dtype"])).tolist()
    return list(value)  # type: ignore[call-overload]


def test_ratio_figure_numbers() -> None:
    snap = snapshot("plain")
    df, names = figures.estimate_ratio_frame(snap["estimates"][:2])
    assert names == ["Cma"]  # Cm0 is predicted 0: table only
    assert df["value"].iloc[0] == pytest.approx(-0.66 / -0.6, rel=1e-12)
    assert df["std_error"].iloc[0] == pytest.approx(0.011 / 0.6, rel=1e-12)
    spec = json.loads(figures.estimates_figure("longitudinal", snap["estimates"][:2]))
    (points, line) = spec["data"]
    assert _array(points["error_y"]["array"]) == [pytest.approx(2 * 0.011 / 0.6)]
    assert _array(line["y"]) == [1.0, 1.0] and spec["layout"]["xaxis"]["ticktext"] == ["Cma"]
    assert figures.estimates_figure("longitudinal", snap["estimates"][1:2]) is None
