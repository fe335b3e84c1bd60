"""The exported JSBSim aircraft (aerodynamics of a built database inside a complete minimal
aircraft file) loads in JSBSim, trims, and its short-period and Dutch-roll frequencies agree
with ftdb's linear model of the same database within 2 %."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.aero.export_jsbsim import airframe_of, write_aircraft
from analysis.aero.validate import aircraft_model, model_modes
from analysis.jobs.aero import build_database, load_database
from ftdb.catalog import Catalog
from tests.aero_data import AIRCRAFT, aero_set, catalog_copy

jsbsim = pytest.importorskip("jsbsim")

ALTITUDE, VTAS = 1500.0, 58.0  # m, m/s: inside the flown envelope
FT = 0.3048
LON = ("Vt", "Alpha", "Theta", "Q")
LAT = ("Beta", "Phi", "P", "R")


def _pair(eigs: np.ndarray, fastest: bool) -> complex:
    pairs = sorted((e for e in eigs if e.imag > 1e-6), key=abs)
    assert pairs, eigs
    return complex(pairs[-1] if fastest else pairs[0])


def test_jsbsim_trims_and_matches_the_linear_model(tmp_path_factory) -> None:
    st = aero_set(tmp_path_factory.mktemp("aero-set"))
    url, data = catalog_copy(st, tmp_path_factory.mktemp("aero-jsbsim"))
    cat = Catalog.open(url=url, data=data)
    build_database(cat, AIRCRAFT)
    _, tables = load_database(cat, AIRCRAFT)
    with cat.session() as s:
        definition = dict(cat.aircraft(s, AIRCRAFT).definition)
    cat.close()
    cfg = definition["configurations"][0]
    cfg["ixz"] = 0.08 * cfg["ix"]  # a product of inertia (both models), for its sign
    thrust_max = float(np.max(definition["thrust"]["thrust"]))
    root = tmp_path_factory.mktemp("jsbsim-root")
    frame = airframe_of(definition["geometry"], cfg)
    name = write_aircraft(root, "ftdb_light", tables, frame, thrust_max)

    # ftdb: the database at the trim condition (alpha, Mach found by iterating the trim)
    aero = tables.at(alpha=0.03, mach=0.17)
    for _ in range(3):
        ours = model_modes(aircraft_model(definition, "clean", aero), altitude=ALTITUDE,
                           vtas=VTAS)  # fmt: skip
        aero = tables.at(alpha=ours["alpha"], mach=ours["mach"])

    fdm = jsbsim.FGFDMExec(str(root))
    fdm.set_debug_level(0)
    assert fdm.load_model(name)
    fdm["ic/h-sl-ft"] = ALTITUDE / FT
    fdm["ic/vt-fps"] = VTAS / FT
    fdm["ic/gamma-deg"] = 0.0
    fdm["propulsion/set-running"] = -1
    fdm.run_ic()
    fdm["simulation/do_simple_trim"] = 1  # full trim; raises TrimFailureError if it fails
    assert fdm["aero/alpha-rad"] == pytest.approx(ours["alpha"], abs=0.003)
    lin = jsbsim.FGLinearization(fdm)
    a = np.asarray(lin.system_matrix)
    names = list(lin.x_names)

    def sub(states: tuple[str, ...]) -> np.ndarray:
        idx = [names.index(n) for n in states]
        return a[np.ix_(idx, idx)]

    sp = _pair(np.linalg.eigvals(sub(LON)), fastest=True)
    dr = _pair(np.linalg.eigvals(sub(LAT)), fastest=True)
    assert abs(sp) == pytest.approx(ours["short_period_wn"], rel=0.02)
    assert abs(dr) == pytest.approx(ours["dutch_roll_wn"], rel=0.02)
