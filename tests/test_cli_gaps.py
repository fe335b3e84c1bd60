"""CLI gaps: design prediction on both axes and its option checks, --version, -h, JSON errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ftdb.catalog import Catalog
from tests.cli_run import run_cli
from tests.test_design_cli import DEFINITION

# The definition with the trim terms and polar that make the longitudinal model carry airspeed.
SPEED_DEFINITION = {
    **DEFINITION,
    "name": "ac-speed",
    "predicted": {**DEFINITION["predicted"], "Cm0": 0.02, "polar": {"cd0": 0.03, "k": 0.05}},
}
DESIGN = ["design", "3211", "-A", "0.01", "--omega-n", "3.5"]
PREDICT = ["--aircraft", "ac-speed", "--vtas", "53.6", "--altitude", "1000"]


@pytest.mark.parametrize(("axis", "driven"), [("pitch", "longitudinal"), ("roll", "lateral")])
def test_design_predicts_on_both_axes(catalog: Catalog, capsys, axis: str, driven: str):
    catalog.add_aircraft(SPEED_DEFINITION)
    code, out, err = run_cli(capsys, *DESIGN, "--axis", axis, *PREDICT, "--json")
    assert code == 0, err
    data = json.loads(out)["assessment"]
    assert list(data["bounds"]) == [driven]
    bounds = data["bounds"][driven]
    if driven == "longitudinal":  # the speed model measures airspeed too
        assert "vtas" in bounds["outputs"] and bounds["noise"]["vtas"] > 0
    # every derivative the input excites has a finite bound (a roll input leaves the rudder's
    # derivatives unidentifiable)
    std = np.asarray(bounds["std"], dtype=float)
    excited = np.array([not p.endswith("dr") for p in bounds["parameters"]])
    assert np.all(np.isfinite(std[excited])) and np.all(std[excited] > 0)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--axis", "bogus"], "--axis 'bogus' is not an axis: use one of pitch, roll"),
        (["--aircraft", "ac"], "--aircraft predicts the response: add --vtas"),
        (["--aircraft", "ac", "--vtas", "50"], "needs both --vtas [m/s] and --altitude"),
        (["--vtas", "50", "--altitude", "0"], "add it"),
        (["--limit", "alpha=0.1"], "--limit and --configuration apply to a prediction"),
    ],
)
def test_design_refuses_bad_requests_in_one_line(capsys, extra: list[str], needle: str):
    code, out, err = run_cli(capsys, *DESIGN, *extra)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("error: ") and needle in err


def test_multisine_axes_are_checked(capsys):
    args = ["design", "multisine", "-A", "0.02", "--axes", "pitch,elevon", "--duration", "12"]
    code, _, err = run_cli(capsys, *args)
    assert code == 2 and "--axes 'elevon' is not an axis" in err


def test_aircraft_with_save_stores_without_prediction(catalog: Catalog, capsys):
    catalog.add_aircraft(SPEED_DEFINITION)
    code, out, err = run_cli(capsys, *DESIGN, "--aircraft", "ac-speed", "--save", "d", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert "assessment" not in data and data["id"] is not None


def test_version_and_short_help(capsys):
    from ftdb import __version__

    code, out, _ = run_cli(capsys, "--version")
    assert code == 0 and out.strip() == f"ftdb {__version__}"
    for args in (["-h"], ["design", "-h"], ["design", "3211", "-h"], ["analyze", "polar", "-h"]):
        code, out, _ = run_cli(capsys, *args)
        assert code == 0 and out.startswith("Usage: ftdb"), args
        assert "-h, --help" in out, args


def test_errors_under_json_are_json_with_the_same_exit_code(capsys):
    code_text, _, err_text = run_cli(capsys, *DESIGN, "--axis", "bogus")
    code, out, err = run_cli(capsys, *DESIGN, "--axis", "bogus", "--json")
    assert code == code_text == 2 and out == "" and err.count("\n") == 1
    assert json.loads(err) == {"error": err_text.removeprefix("error: ").strip()}
    # a Click usage error (missing option) and a failure (exit 1) alike
    code, _, err = run_cli(capsys, "design", "3211", "--omega-n", "3", "--json")
    assert code == 2 and "--amplitude" in json.loads(err)["error"]
    code, _, err = run_cli(capsys, *DESIGN, "--band", "1,x", "--json")
    assert code == 1 and json.loads(err) == {"error": "--band expects LO,HI in rad/s, got '1,x'"}
