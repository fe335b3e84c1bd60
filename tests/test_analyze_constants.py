"""The constants of a derivatives run: a record's sidecar values (mass, inertias, local
gravity; ``Record.meta["values"]``) take the place of the configuration's, the aircraft's
``[thrust] arm`` reaches a model with a thrust moment, and the run records what it used.
Truth: the estimation model's own simulation (``tests.analyze_sim``) with white noise."""

from __future__ import annotations

import json

import pytest

from analysis.estimation import AircraftConstants, EstimationError
from analysis.estimation.models import load_model_file
from analysis.jobs.derivatives_plan import constants_used
from ftdb.maneuvers import ManeuverSpec, add_maneuvers
from ftdb.models import Record
from ftdb.runs import run_summary
from tests.analyze_sim import TRUTH, UNITS, constants, definition, fly, within
from tests.catalog_fill import add_record_with_data
from tests.cli_run import run_cli

SIDECAR_MASS = 1.25  # the record's mass as a multiple of the configuration's
LOCAL_G = 9.78  # m/s^2


def _maneuver(catalog, values: dict) -> int:
    """One short-period maneuver flown at SIDECAR_MASS x the configuration's mass and LOCAL_G,
    its record carrying ``values`` as its sidecar values."""
    d = definition()
    c = constants(d)
    c.update(mass=c["mass"] * SIDECAR_MASS, g=LOCAL_G)
    t, ch = fly(TRUTH, seed=5, consts=c)
    rec = add_record_with_data(catalog, "ftdb-light", "K1", t, ch, UNITS)
    with catalog.session() as s:
        r = s.get(Record, rec)
        r.meta = {**(r.meta or {}), "values": values}
        ac = catalog.aircraft(s, "ftdb-light")
        spec = ManeuverSpec(t_start=0.0, t_end=float(t[-1]), type="short_period", axis="pitch",
                            configuration_id=ac.configurations[0].id)  # fmt: skip
        return add_maneuvers(s, r, [spec])[0].id


@pytest.fixture
def light(catalog):
    catalog.add_aircraft(definition())
    return catalog


def _run(capsys, mid: int) -> dict:
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", str(mid), "--model",
                             "short_period", "--outputs", "alpha,q", "--json")  # fmt: skip
    assert code == 0, err
    return json.loads(out)


def test_sidecar_mass_and_gravity_reach_the_estimate(light, capsys):
    mass = constants(definition())["mass"] * SIDECAR_MASS
    mid = _maneuver(light, {"mass": mass, "gravity": LOCAL_G})
    res = _run(capsys, mid)
    params = run_summary(light, res["run_id"])["parameters"]
    assert params["constants"]["mass"] == pytest.approx(mass)
    assert params["constants"]["g"] == pytest.approx(LOCAL_G)
    assert params["constants_from_record"] == ["gravity", "mass"]
    assert within(res["estimates"], res["std_errors"], TRUTH) == {}


def test_without_the_sidecar_mass_the_lift_derivatives_scale(light, capsys):
    """Control: the same data with the configuration's mass puts CLa off by the mass ratio
    (so the test above can fail)."""
    mid = _maneuver(light, {})
    res = _run(capsys, mid)
    params = run_summary(light, res["run_id"])["parameters"]
    assert params["constants_from_record"] == []
    assert "g" in params["constants"] and params["constants"]["g"] == pytest.approx(9.80665)
    assert res["estimates"]["CLa"] == pytest.approx(TRUTH["CLa"] / SIDECAR_MASS, rel=0.03)


MOMENT_MODEL = """
name = "sp-thrust"
structure = "short_period"
outputs = ["alpha", "q"]
inputs = ["de"]
[thrust]
force = true
moment = true
[coefficients]
CL = { CL0 = "1", CLa = "alpha", CLde = "de" }
Cm = { Cm0 = "1", Cma = "alpha", Cmq = "qhat", Cmde = "de" }
"""


def test_thrust_arm_from_the_aircraft_or_refused(tmp_path):
    """A model with a thrust moment takes the arm the aircraft gives; with none it is
    refused by name, never run with an arm of 0."""
    path = tmp_path / "sp-thrust.toml"
    path.write_text(MOMENT_MODEL)
    mdl = load_model_file(path).model
    base = dict(s=16.2, b=10.9, cbar=1.49, mass=1100.0, ix=1.0, iy=1800.0, iz=1.0)
    assert constants_used(mdl, AircraftConstants(**base, thrust_arm=0.3))["thrust_arm"] == 0.3
    with pytest.raises(EstimationError, match="thrust_arm"):
        mdl.check_constants(AircraftConstants(**base).as_dict())
