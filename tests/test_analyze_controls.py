"""Run controls and request checks of `ftdb analyze derivatives`: --start, --x0, --max-iter,
--tol, --interpolation, --noise reach the estimator and are recorded on the run; a control
the method does not take, a model on a maneuver of another axis and a zero start are refused
in one line before a run starts; a measured qdot is used by equation error. Truth: the
estimation model's own simulation (``tests.analyze_sim``) with white noise."""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest

from analysis.estimation import Maneuver, Parameter, available_models, get_model, register_model
from analysis.estimation.equation_error import equation_error
from ftdb.maneuvers import ManeuverSpec, add_maneuvers
from ftdb.models import AnalysisRun, Record
from ftdb.runs import run_summary
from tests.analyze_sim import TRUTH, UNITS, constants, definition, fly, within
from tests.catalog_fill import add_record_with_data
from tests.cli_run import run_cli

oe_module = importlib.import_module("analysis.estimation.output_error")


def _add(catalog, sortie: str, t, ch, maneuver_type: str, axis: str = "none") -> int:
    rec = add_record_with_data(catalog, "ftdb-light", sortie, t, ch, UNITS)
    with catalog.session() as s:
        ac = catalog.aircraft(s, "ftdb-light")
        spec = ManeuverSpec(t_start=0.0, t_end=float(t[-1]), type=maneuver_type, axis=axis,
                            configuration_id=ac.configurations[0].id)  # fmt: skip
        return add_maneuvers(s, s.get(Record, rec), [spec])[0].id


@pytest.fixture
def one(catalog):
    """One short-period maneuver (id 1) without a qdot channel."""
    catalog.add_aircraft(definition())
    t, ch = fly(TRUTH, seed=11, step=0.4)
    ch.pop("qdot")
    _add(catalog, "C1", t, ch, "short_period", "pitch")
    return catalog, t, ch


def _runs(catalog) -> int:
    with catalog.session() as s:
        return s.query(AnalysisRun).count()


def test_controls_reach_the_estimator_and_are_recorded(one, capsys, monkeypatch, tmp_path):
    catalog, t, ch = one
    seen: list[dict] = []
    real = oe_module.output_error

    def spy(*args, **kw):
        seen.append(kw)
        return real(*args, **kw)

    monkeypatch.setattr(oe_module, "output_error", spy)
    start = {k: 1.1 * v for k, v in TRUTH.items()}
    (tmp_path / "start.toml").write_text("".join(f"{k} = {v!r}\n" for k, v in start.items()))
    code, out, err = run_cli(
        capsys, "analyze", "derivatives", "-m", "1", "--start", "start.toml", "--x0",
        "alpha=first,q=0", "--max-iter", "40", "--tol", "1e-5", "--interpolation", "hold",
        "--noise", "full", "--json",
    )  # fmt: skip
    assert code == 0, err
    kw = seen[-1]
    assert kw["start"] == pytest.approx(start) and kw["start_method"] == "model"
    assert kw["x0_free"] == [] and kw["x0_values"] == [{"alpha": ch["alpha"][0], "q": 0.0}]
    assert (kw["max_iter"], kw["tol_cost"], kw["interpolation"], kw["full_r"]) == (
        40, 1e-5, "hold", True)  # fmt: skip
    res = json.loads(out)
    summary = run_summary(catalog, res["run_id"])
    c = summary["parameters"]["controls"]
    assert c["start"] == "start.toml" and c["start_values"] == pytest.approx(start)
    assert c["x0"] == {"alpha": "first", "q": 0.0}
    assert (c["max_iter"], c["tol"], c["interpolation"], c["noise"]) == (40, 1e-5, "hold", "full")
    assert summary["result"]["start"] == pytest.approx(start)
    # a previous run's estimates as start values
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--start",
                             f"run:{res['run_id']}", "--json")  # fmt: skip
    assert code == 0, err
    assert seen[-1]["start"] == pytest.approx({k: res["estimates"][k] for k in TRUTH})
    # the estimates of the default run (equation-error start, x0 estimated) are near truth
    assert "x0_free" not in seen[-1]
    assert not within(json.loads(out)["estimates"], json.loads(out)["std_errors"], TRUTH)


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--method", "ee", "--max-iter", "5"), "method ee does not take max_iter"),
        (("--method", "fem", "--x0", "first"), "x0 is for oe, soe"),
        (("--x0", "beta=0"), "not a state"),
        (("--start", "nofile.toml"), "not a file"),
        (("--gain", "3"), "gain is for soe"),
        (("--method", "soe", "--noise", "alpha=0.1,q=0.1"), "noise must be"),
        (("--interpolation", "spline"), "--interpolation must be linear, cubic, hold"),
    ],
)
def test_bad_control_is_refused_in_one_line(one, capsys, args, words):
    catalog = one[0]
    code, _, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", *args)
    assert code != 0 and words in err and len(err.strip().splitlines()) == 1, err
    assert _runs(catalog) == 0


def test_model_that_does_not_fit_is_refused(catalog, capsys):
    """A short-period model on an aileron roll: refused (and by --check), naming the model
    that fits and --force; --force runs it anyway."""
    catalog.add_aircraft(definition())
    t, ch = fly(TRUTH, seed=12)
    _add(catalog, "R1", t, ch, "aileron_roll", "roll")
    for extra in ((), ("--check",)):
        code, _, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", *extra)
        assert code != 0 and len(err.strip().splitlines()) == 1
        assert "does not fit maneuver 1 (aileron_roll" in err and "--model lateral" in err
        assert "--force" in err
    assert _runs(catalog) == 0
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--force", "--check")
    assert code == 0 and out.startswith("ok:"), err
    assert _runs(catalog) == 0
    # an input that does not move is no excitation, whatever the type says
    t2, ch2 = fly(TRUTH, seed=13, amplitude=0.0)
    _add(catalog, "R2", t2, ch2, "short_period", "pitch")
    code, _, err = run_cli(capsys, "analyze", "derivatives", "-m", "2", "--check")
    assert code != 0 and "de do not move" in err
    # missing channels: named with how to get them (ftdb.derivations.derivation_hint)
    code, _, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--model", "lateral",
                           "--force", "--check")  # fmt: skip
    assert code != 0 and "lacks channel(s) da, dr" in err and "(da: " in err


def test_measured_qdot_is_used_by_equation_error(catalog, capsys):
    catalog.add_aircraft(definition())
    t, ch = fly(TRUTH, seed=14, step=0.4)
    _add(catalog, "Q1", t, ch, "short_period", "pitch")
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--method", "ee",
                             "--json")  # fmt: skip
    assert code == 0, err
    res = json.loads(out)
    params = run_summary(catalog, res["run_id"])["parameters"]
    assert params["controls"]["measured_rates"] == ["qdot"]
    mdl = get_model("short_period", outputs=("alpha", "q"))
    c = constants(definition())
    with_qdot = equation_error(mdl, Maneuver(t, ch, "q"), c, skip_missing=True)
    no_qdot = equation_error(mdl, Maneuver(t, {k: v for k, v in ch.items() if k != "qdot"}, "n"),
                             c, skip_missing=True)  # fmt: skip
    cm = ("Cm0", "Cma", "Cmq", "Cmde")
    for k in cm:
        assert res["estimates"][k] == pytest.approx(with_qdot.estimates[k], rel=1e-9), k
    # differentiated noisy q gives other Cm estimates, by more than 1e-3 relative
    assert max(abs(no_qdot.estimates[k] / with_qdot.estimates[k] - 1) for k in cm) > 1e-3
    assert not within(res["estimates"], res["std_errors"], {k: TRUTH[k] for k in cm})


ZERO = "test_zero_start_short_period"


def _zero_model() -> None:
    """A dimensional short period without an equation-error form, every default 0."""

    def f(x, u, p, c):
        a, q = x[..., 0], x[..., 1]
        ad = p["Za"] * a + q + p["Zde"] * u["de"]
        qd = p["Ma"] * a + p["Mq"] * q + p["Mde"] * u["de"]
        return np.stack(np.broadcast_arrays(ad, qd), axis=-1)

    if ZERO not in available_models():
        register_model(ZERO, f, lambda x, xdot, u, p, c: x, states=("alpha", "q"),
                       outputs=("alpha", "q"), inputs=("de",),
                       parameters=[Parameter(n, "1/s", 0.0)
                                   for n in ("Za", "Zde", "Ma", "Mq", "Mde")])  # fmt: skip


def test_model_without_equation_error_starts_from_predicted(catalog, capsys, monkeypatch):
    _zero_model()
    d = definition()
    catalog.add_aircraft(d)
    t, ch = fly(TRUTH, seed=15)
    _add(catalog, "Z1", t, ch, "short_period", "pitch")
    code, _, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--model", ZERO)
    assert code != 0 and "would start at 0" in err and "--start" in err
    assert _runs(catalog) == 0
    predicted = {"Za": -1.5, "Zde": -0.1, "Ma": -8.0, "Mq": -3.0, "Mde": -12.0}
    catalog.add_aircraft({**d, "predicted": predicted}, replace=True)  # now with predictions
    seen: list[dict] = []
    real = oe_module.output_error
    monkeypatch.setattr(oe_module, "output_error", lambda *a, **k: seen.append(k) or real(*a, **k))
    run_cli(capsys, "analyze", "derivatives", "-m", "1", "--model", ZERO, "--max-iter", "2")
    assert seen and seen[0]["start"] == predicted and seen[0]["start_method"] == "model"
    with catalog.session() as s:
        run = s.query(AnalysisRun).one()
        assert run.parameters["controls"]["start"] == "predicted"


def test_only_the_inertias_the_model_uses_are_needed(catalog, capsys):
    d = definition()
    cfg = d["configurations"][0]
    for k in ("ix", "iz", "ixz"):
        cfg.pop(k)
    catalog.add_aircraft(d)
    t, ch = fly(TRUTH, seed=16)
    _add(catalog, "I1", t, ch, "short_period", "pitch")
    code, out, err = run_cli(capsys, "analyze", "derivatives", "-m", "1", "--check")
    assert code == 0 and out.startswith("ok:"), err  # the short period uses iy only


def test_batch_shares_the_controls(one, capsys):
    catalog = one[0]
    t, ch = fly(TRUTH, seed=17, step=0.5)
    _add(catalog, "C2", t, ch, "short_period", "pitch")
    code, _, err = run_cli(capsys, "analyze", "batch", "-m", "1,2", "--method", "ee",
                           "--max-iter", "5")  # fmt: skip
    assert code != 0 and "method ee does not take max_iter" in err
    assert _runs(catalog) == 0
    code, out, err = run_cli(capsys, "analyze", "batch", "-m", "1,2", "--x0", "smoothed",
                             "--max-iter", "40", "--interpolation", "hold", "--json")  # fmt: skip
    assert code == 0, err
    with catalog.session() as s:
        runs = s.query(AnalysisRun).all()
        assert len(runs) == 2
        for run in runs:
            c = run.parameters["controls"]
            assert (c["x0"], c["max_iter"], c["interpolation"]) == (
                {"alpha": "smoothed", "q": "smoothed"}, 40, "hold")  # fmt: skip
