"""Short-period derivatives job against 6-DOF truth (issue 5): the short period identifies
Cmq + Cmadot and Cma + Cmadot Z_alpha cbar/(2V), not Cmadot. With Cmadot left out, the job's
Cma was that effective value (here: -0.444 for -0.613, -27.5 %; Cmq -19.79 for Cmq + Cmadot
-19.67; every demo sortie 7-37 % small). The job now fixes Cmadot at the predicted value
(``[predicted]``, 12 % off the truth here): Cma -0.640 (+4.4 %), Cmq -11.59 (-6.6 %) when
only Cmadot was fixed; since issue 19 CLq, CLadot and the polar's drag are fixed there too.
Truth: ftdb.sim 6-DOF (ftdb-light clean, 1500 m, 60 m/s, 3211 elevator), white sensor noise
of the demo sensors."""

from __future__ import annotations

import numpy as np
import pytest

sim = pytest.importorskip("ftdb.sim")

from analysis.jobs.derivatives import run_derivatives  # noqa: E402
from ftdb.runs import run_summary  # noqa: E402
from ftdb.sim.sensors import ChannelError, SensorModel, demo_errors  # noqa: E402
from tests.catalog_fill import add_maneuver_record, sim_aircraft_definition  # noqa: E402

UNITS = {"alpha": "rad", "q": "rad/s", "theta": "rad", "az": "m/s^2", "de": "rad",
         "qbar": "Pa", "vtas": "m/s"}  # fmt: skip


def _definition(predicted: bool) -> dict:
    d = sim_aircraft_definition("ftdb-light", "I")
    if predicted:
        d["predicted"] = sim.get_aircraft("ftdb-light").to_definition()["predicted"]
    return d


def _fly(catalog, name: str, seed: int, dt: float) -> None:
    ac = sim.get_aircraft("ftdb-light")
    tp = sim.trim(ac, altitude=1500.0, vtas=60.0)
    errors = {k: ChannelError(noise=e.noise) for k, e in demo_errors().items()}
    de = {"de": lambda t: sim.inputs.multistep(t, t0=1.0, dt=dt, amplitude=0.03)}
    res = sim.simulate(ac, tp, duration=10.0, inputs=de, dt=0.005, rate=50.0, seed=seed,
                       sensors=SensorModel(errors=errors))  # fmt: skip
    _, m = res.measured["fast"]
    ch = {k: np.asarray(m[k], float) for k in UNITS if k in m}
    ch["alpha"] = np.asarray(m["alpha_vane"], float)
    ch["qbar"], ch["vtas"] = (np.asarray(res.true[k], float) for k in ("qbar", "vtas"))
    add_maneuver_record(catalog, "ftdb-light", name, res.t, ch, UNITS, "short_period")


@pytest.mark.parametrize("predicted", [True, False])
def test_short_period_cma_against_6dof_truth(catalog, predicted):
    """With a predicted Cmadot the job fixes it there and Cma, CLa, Cmde are within 5 % of
    truth, Cmq within 10 % (it carries the prediction's Cmadot error, 0.87 of -12.4);
    without one (Cmadot left out) Cma is the effective value, more than 15 % small."""
    catalog.add_aircraft(_definition(predicted))
    _fly(catalog, "S1", 1, 0.35)
    _fly(catalog, "S2", 2, 0.5)
    ac = sim.get_aircraft("ftdb-light")
    aero, pred = ac.aero_for("clean"), ac.predicted_aero("clean")
    res = run_derivatives(catalog, "type=short_period", model="short_period")
    params = run_summary(catalog, res.run_id)["parameters"]
    e = res.estimates
    if predicted:
        assert {k: params["predicted_fixed"][k] for k in ("CLq", "CLadot", "Cmadot")} == {
            k: pytest.approx(getattr(pred, k), rel=1e-6) for k in ("CLq", "CLadot", "Cmadot")
        }
        # the drag of the predicted polar, linearised at alpha 0
        assert params["predicted_fixed"]["CDa"] == pytest.approx(2 * pred.k * pred.CL0 * pred.CLa)
        for k in ("CLa", "Cma", "Cmde"):
            assert e[k] == pytest.approx(getattr(aero, k), rel=0.05), k
        assert e["Cmq"] == pytest.approx(aero.Cmq, rel=0.10)
    else:
        assert params["predicted_fixed"] == {}
        assert e["Cma"] / aero.Cma < 0.85
        assert e["Cmq"] == pytest.approx(aero.Cmq + aero.Cmadot, rel=0.05)


def test_predicted_fixed_yields_to_the_caller(catalog):
    """``absent=("Cmadot",)`` or ``predicted_fixed=()`` keeps Cmadot out (effective Cma)."""
    catalog.add_aircraft(_definition(True))
    _fly(catalog, "S1", 1, 0.35)
    aero = sim.get_aircraft("ftdb-light").aero_for("clean")
    for kw in ({"absent": ("Cmadot",)}, {"predicted_fixed": ()}):
        res = run_derivatives(catalog, "type=short_period", model="short_period", **kw)
        fixed = run_summary(catalog, res.run_id)["parameters"]["predicted_fixed"]
        assert "Cmadot" not in fixed, kw
        assert res.estimates["Cma"] / aero.Cma < 0.85, kw
