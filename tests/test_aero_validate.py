"""Proof of match and the `ftdb aero` commands: the updated database flies held-out maneuvers
closer to the measurements than the prediction (TIC), stored with its version; build, list,
show, export and validate from the command line; the Aero database page under AppTest."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from analysis.aero.export_tables import load_npz
from analysis.jobs.aero import load_database, validate_database
from app.cli import app
from app.cli import main as cli_main
from ftdb.catalog import Catalog, RequestError
from tests.aero_data import AIRCRAFT, aero_set, catalog_copy

runner = CliRunner()


@pytest.fixture(scope="module")
def cli_catalog(tmp_path_factory: pytest.TempPathFactory, monkeypatch_module):
    st = aero_set(tmp_path_factory.mktemp("aero-set"))
    url, data = catalog_copy(st, tmp_path_factory.mktemp("aero-cli"))
    monkeypatch_module.setenv("FTDB_URL", url)
    monkeypatch_module.setenv("FTDB_DATA", data)
    monkeypatch_module.setenv("FTDB_USER", "aero-engineer")
    return st, url, data


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def _ok(args: list[str]) -> str:
    res = runner.invoke(app, args, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res.stdout


def test_cli_build_export_validate_and_the_page(cli_catalog, tmp_path, capsys) -> None:
    st, url, data = cli_catalog
    built = json.loads(_ok(["aero", "build", AIRCRAFT, "--json"]))
    assert built["version"] == 1 and sorted(built["runs"]) == sorted(st.runs)
    listed = json.loads(_ok(["aero", "list", AIRCRAFT, "--json"]))
    assert [r["version"] for r in listed] == [1]
    xml = tmp_path / "aero.xml"
    _ok(["aero", "export", AIRCRAFT, "-f", "jsbsim", "-o", str(xml)])
    import xml.etree.ElementTree as ET

    root = ET.parse(xml).getroot()
    assert root.tag == "aerodynamics"
    assert {a.get("name") for a in root.iter("axis")} == {"X", "Y", "Z", "ROLL", "PITCH", "YAW"}
    npz = tmp_path / "aero.npz"
    _ok(["aero", "export", AIRCRAFT, "-f", "npz", "-o", str(npz)])
    cat = Catalog.open(url=url, data=data)
    _, tables = load_database(cat, AIRCRAFT)
    assert load_npz(npz)["Cnr"](alpha=0.03, mach=0.17) == pytest.approx(
        tables.at(alpha=0.03, mach=0.17)["Cnr"])  # fmt: skip

    out = json.loads(_ok(["aero", "validate", AIRCRAFT, *map(str, st.held_out), "--json"]))
    sm = out["summary"]
    assert sm["updated_mean"] < sm["predicted_mean"], sm
    for m in out["tic"]:  # every held-out maneuver: the updated model is closer on average
        assert np.mean(list(m["updated"].values())) < np.mean(list(m["predicted"].values()))
    summary, _ = load_database(cat, AIRCRAFT)
    assert summary["validation"]["maneuvers"] == st.held_out
    with pytest.raises(RequestError, match="went into the database"):
        validate_database(cat, AIRCRAFT, [st.build_maneuvers[0]], store=False)
    cat.close()
    with pytest.raises(SystemExit) as exit_info:
        cli_main(["aero", "build", AIRCRAFT, "--axes", "alpha,CL"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "axes alpha, CL" in err[0], err

    pytest.importorskip("streamlit")
    from streamlit.testing.v1 import AppTest

    at = AppTest.from_string("from app.dashboard.views.aero import render\nrender()",
                             default_timeout=60)  # fmt: skip
    at.run()
    assert not at.exception and not at.error, [e.value for e in (*at.exception, *at.error)]
    heads = [h.value for h in at.subheader]
    assert heads[:1] == ["Coefficients"] and "Proof of match" in heads
    assert at.metric[0].value == f"{sm['updated_mean']:.3f}"
    at.selectbox(key="ad_coef").set_value("Cnr").run()
    assert not at.exception
    assert "Cnr table" in [h.value for h in at.subheader]
    assert len(at.get("plotly_chart")) == 3  # carpet, flight vs predicted, overlays
