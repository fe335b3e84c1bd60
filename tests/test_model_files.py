"""Model files: the built-in models as files give the estimates of the Python models they
replace (loaded from git at REFERENCE), model-file options against data of known truth, and
one-line errors for bad files."""

from __future__ import annotations

import subprocess
import types
from pathlib import Path

import numpy as np
import pytest

from analysis.estimation import equation_error, output_error
from analysis.estimation.models import lateral, short_period
from analysis.estimation.synthetic import AIRCRAFT as _AIRCRAFT
from analysis.estimation.synthetic import lateral_maneuver, short_period_maneuver

# last commit with the Python built-in models (analysis/estimation/models/longitudinal.py,
# lateral.py); the parity tests load them from there
REFERENCE = "a707f209bdda60da1c365df1a0572e1f881f2c25"
ROOT = Path(__file__).resolve().parents[1]

# the old Python models take g from the caller only (no defaults)
AIRCRAFT = {**_AIRCRAFT.as_dict(), "g": 9.80665}


def _git_source(path: str) -> str:
    try:
        out = subprocess.run(
            ["git", "show", f"{REFERENCE}:{path}"], cwd=ROOT, capture_output=True, text=True,
            timeout=30, check=False,
        )  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        pytest.skip("git is not available for the reference models")
    if out.returncode != 0:
        pytest.skip(f"reference commit {REFERENCE[:10]} is not in this clone")
    return out.stdout


@pytest.fixture(scope="module")
def old():
    """The Python models of REFERENCE as a module namespace (short_period, lateral, ...)."""
    common = types.ModuleType("_reference_common")
    exec(compile(_git_source("analysis/estimation/models/_common.py"), "_common", "exec"),
         common.__dict__)  # fmt: skip
    ns = types.ModuleType("_reference_models")
    for path in ("longitudinal.py", "lateral.py"):
        src = _git_source(f"analysis/estimation/models/{path}")
        src = src.replace("from analysis.estimation.models import _common as cm\n", "")
        ns.__dict__["cm"] = common
        exec(compile(src, path, "exec"), ns.__dict__)
    return ns


# the Python short period carried speed terms its equations never used (always 0); the file
# leaves them out
_DROPPED = {"CLV", "CDV", "CmV"}
# the file adds CLadot, "predicted" (left out, 0, outside the derivatives job)
_ADDED = {"CLadot"}


def _close(a: dict[str, float], b: dict[str, float], rel: float) -> None:
    assert set(a) - set(b) <= _ADDED and set(b) - set(a) <= _DROPPED
    assert all(b[k] == 0.0 for k in set(b) - set(a))
    assert all(a[k] == 0.0 for k in set(a) - set(b))
    for k in set(a) & set(b):
        assert a[k] == pytest.approx(b[k], rel=rel, abs=1e-12), k


# Output error iterates to a tolerance (tol_param 1e-7 on the relative parameter change), so
# two implementations that differ in rounding (1e-16) agree to about that tolerance; 1e-6.
@pytest.mark.parametrize("alpha_dot", [False, True])
def test_short_period_file_matches_python_model(old, alpha_dot):
    man, _, _ = short_period_maneuver(np.random.default_rng(3), duration=12.0, dt=0.04)
    kw = {"outputs": ("alpha", "q", "az"), "gravity": "level", "alpha_dot": alpha_dot}
    new_m, old_m = short_period(**kw), old.short_period(**kw)
    if alpha_dot:
        new_m = new_m.with_parameters(fixed={"Cmadot": -4.0})
        old_m = old_m.with_parameters(fixed={"Cmadot": -4.0})
    a = output_error(new_m, man, AIRCRAFT, bias_free=("q", "az"))
    b = output_error(old_m, man, AIRCRAFT, bias_free=("q", "az"))
    _close(a.estimates, b.estimates, 1e-6)
    _close(a.std_errors, b.std_errors, 1e-6)
    a = equation_error(new_m, man, AIRCRAFT)
    b = equation_error(old_m, man, AIRCRAFT)
    _close(a.estimates, b.estimates, 1e-9)
    _close(a.std_errors, b.std_errors, 1e-9)


def test_lateral_file_matches_python_model(old):
    man, _, _ = lateral_maneuver(np.random.default_rng(4), duration=24.0, dt=0.04)
    for absent in (("CYp", "CYda", "Cl0", "Cn0"),):
        new_m, old_m = lateral(absent=absent), old.lateral(absent=absent)
        a = output_error(new_m, man, AIRCRAFT, bias_free=("beta", "ay"))
        b = output_error(old_m, man, AIRCRAFT, bias_free=("beta", "ay"))
        _close(a.estimates, b.estimates, 1e-6)
        _close(a.std_errors, b.std_errors, 1e-6)
        a = equation_error(new_m, man, AIRCRAFT)
        b = equation_error(old_m, man, AIRCRAFT)
        _close(a.estimates, b.estimates, 1e-9)


def test_longitudinal_file_matches_python_model(old):
    """Same state and output equations (speed terms on) at random states and parameters."""
    from analysis.estimation.models import longitudinal

    rng = np.random.default_rng(0)
    outs = ("vtas", "alpha", "theta", "q", "ax", "az", "qdot")
    new_m = longitudinal(outputs=outs, speed_terms=True, alpha_dot=True)
    old_m = old.longitudinal(outputs=outs, speed_terms=True, alpha_dot=True)
    assert set(new_m.parameter_names) - _ADDED == set(old_m.parameter_names)
    x = rng.normal(size=(4, 9, 4)) * 0.1 + np.array([60.0, 0.05, 0.05, 0.0])
    u = {k: rng.normal(size=9) * 0.1 for k in ("de", "thrust")}
    u |= {"vtas": 60 + rng.normal(size=9), "qbar": 2000 + rng.normal(size=9),
          "v_ref": np.full(9, 58.0)}  # fmt: skip
    p = {k: v + 0.1 * rng.normal() for k, v in new_m.values().items()}
    p |= {k: 0.0 for k in _ADDED}  # the old model has no such term
    c = dict(AIRCRAFT)
    fn, fo = new_m.state_fn(x, u, p, c), old_m.state_fn(x, u, p, c)
    np.testing.assert_allclose(fn, fo, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(new_m.output_fn(x, fn, u, p, c), old_m.output_fn(x, fo, u, p, c),
                               rtol=1e-12, atol=1e-14)  # fmt: skip
    for pn in old_m.parameters:
        q = new_m.parameter(pn.name)
        assert (q.value, q.status, q.unit) == (pn.value, pn.status, pn.unit), pn.name


_GOOD_SP = """
name = "sp"
structure = "short_period"
inputs = ["de"]
[coefficients]
CL = { CL0 = "1", CLa = "alpha", CLde = "de" }
Cm = { Cm0 = "1", Cma = "alpha", Cmq = "qhat", Cmde = "de" }
"""
_GOOD_LAT = """
name = "lat"
structure = "lateral"
inputs = ["da", "dr"]
[coefficients]
CY = { CYb = "beta", CYr = "rhat", CYdr = "dr" }
Cl = { Clb = "beta", Clp = "phat", Clr = "rhat", Clda = "da", Cldr = "dr" }
Cn = { Cnb = "beta", Cnp = "phat", Cnr = "rhat", Cnda = "da", Cndr = "dr" }
"""
_GOOD_LIN = """
name = "lin"
structure = "linear"
states = ["alpha", "q"]
inputs = ["de"]
[matrices]
A = [["Za", "1 + Zq"], ["Ma", "Mq"]]
B = [["Zde"], ["Mde"]]
"""


@pytest.mark.parametrize(
    ("base", "old", "new", "key"),
    [
        (_GOOD_SP, 'name = "sp"', 'name = "sp"\ncolour = "red"', "colour"),
        (_GOOD_SP, 'structure = "short_period"', 'structure = "phugoid"', "structure"),
        (
            _GOOD_SP,
            "[coefficients]",
            '[normalization]\nrates = "c/2V"\n[coefficients]',
            "normalization.rates",
        ),
        (
            _GOOD_SP,
            "[coefficients]",
            '[normalization]\nrates = "b/2V"\n[coefficients]',
            "normalization.rates",
        ),
        (
            _GOOD_SP,
            "[coefficients]",
            '[normalization]\nspeed = "M"\n[coefficients]',
            "normalization.speed",
        ),
        (
            _GOOD_SP,
            "[coefficients]",
            '[dynamic_pressure]\nsource = "constant"\n[coefficients]',
            "dynamic_pressure.density",
        ),
        (
            _GOOD_SP,
            "[coefficients]",
            '[dynamic_pressure]\nsource = "radar"\n[coefficients]',
            "dynamic_pressure.source",
        ),
        (_GOOD_SP, 'inputs = ["de"]', 'inputs = ["de"]\noutputs = ["alpha", "ny"]', "outputs"),
        (_GOOD_SP, 'CLde = "de"', 'CLde = "de", CLq = "qbar_hat"', "coefficients.CL.CLq"),
        (_GOOD_SP, 'CLde = "de"', 'CLde = "dr"', "coefficients.CL.CLde"),
        (_GOOD_SP, "Cm = {", 'CX = { CX0 = "1" }\nCm = {', "coefficients.CX"),
        (
            _GOOD_SP,
            'Cmde = "de" }',
            'Cmde = "de" }\n[parameters]\nCmq = "frozen"',
            "parameters.Cmq",
        ),
        (
            _GOOD_SP,
            'Cmde = "de" }',
            'Cmde = "de" }\n[parameters]\nCmq = { statu = "free" }',
            "parameters.Cmq.statu",
        ),
        (_GOOD_SP, 'Cmde = "de" }', 'Cmde = "de" }\n[parameters]\nCnr = "free"', "parameters.Cnr"),
        (_GOOD_SP, 'Cmde = "de" }', 'Cmde = "de" }\n[parameters]\nCmq = "fixed"', "parameters.Cmq"),
        (_GOOD_LIN, '"1 + Zq"', '"__import__(1)"', "matrices.A[0][1]"),
        (_GOOD_LIN, '"1 + Zq"', '"Zq ** 2"', "matrices.A[0][1]"),
        (_GOOD_LIN, '"1 + Zq"', '"1 +"', "matrices.A[0][1]"),
        (_GOOD_LIN, 'B = [["Zde"], ["Mde"]]', 'B = [["Zde", "Mde"]]', "matrices.B"),
        (_GOOD_LIN, "[matrices]", '[parameters]\nZw = "free"\n[matrices]', "parameters.Zw"),
        (_GOOD_LIN, 'B = [["Zde"], ["Mde"]]', 'B = [["Zde"], ["Mde"]]\nE = [[1]]', "matrices.E"),
        (_GOOD_LIN, "A = [", "A = [[", "not valid TOML"),
    ],
)
def test_bad_model_file_is_one_line_naming_file_and_key(tmp_path, base, old, new, key):
    from analysis.estimation import EstimationError, load_model_file

    assert old in base
    path = tmp_path / "bad_model.toml"
    path.write_text(base.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(EstimationError) as exc:
        load_model_file(path)
    msg = str(exc.value)
    assert "\n" not in msg
    assert str(path) in msg and key in msg, msg


def test_good_model_files_load_and_hash(tmp_path):
    import hashlib

    from analysis.estimation import EstimationError, get_model, load_model_file
    from analysis.estimation.models import available_models, builtin_file

    path = tmp_path / "sp.toml"
    path.write_text(_GOOD_SP, encoding="utf-8")
    mf = load_model_file(path)
    assert mf.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert mf.record() == {"path": str(path), "sha256": mf.sha256, "text": _GOOD_SP}
    assert mf.model.free == ("CL0", "CLa", "CLde", "Cm0", "Cma", "Cmq", "Cmde")
    # inertias: the short period uses Iy only, the lateral model all of them
    assert "ix" not in mf.model.constants and "iy" in mf.model.constants
    assert {"ix", "iz", "ixz"} <= set(get_model("lateral").constants)
    for name in ("short_period", "longitudinal", "lateral"):
        assert name in available_models()
        assert builtin_file(name).model.parameter_names == get_model(name).parameter_names
    assert get_model("short_period").predicted == ("CLq", "CLadot", "CD0", "CDa", "Cmadot")
    assert get_model("lateral").predicted == ("CYp", "CYda")
    # outputs chosen at load time (the job's --outputs), checked against the structure
    assert load_model_file(path, outputs=("alpha", "q", "nz")).model.outputs == ("alpha", "q", "nz")
    with pytest.raises(EstimationError, match=r"sp\.toml: outputs: unknown output\(s\) \['ay'\]"):
        load_model_file(path, outputs=("alpha", "ay"))


@pytest.mark.parametrize("structure", ["short_period", "lateral"])
def test_isa_density_equals_constant_density_at_that_altitude(tmp_path, structure):
    """qbar from ISA(h) V^2/2 (ftdb.atmosphere) against a constant density file at rho(h)."""
    from analysis.estimation import load_model_file
    from ftdb.atmosphere import density

    base = _GOOD_SP if structure == "short_period" else _GOOD_LAT
    h = 2500.0
    files = {}
    for tag, dp in (("isa", 'source = "isa"'), ("rho", f"source = \"constant\"\ndensity = "
                                                       f"{float(density(h))!r}")):  # fmt: skip
        path = tmp_path / f"{tag}.toml"
        path.write_text(base.replace("[coefficients]", f"[dynamic_pressure]\n{dp}\n"
                                     "[coefficients]"), encoding="utf-8")  # fmt: skip
        files[tag] = load_model_file(path).model
    assert "h" in files["isa"].inputs and "qbar" not in files["isa"].inputs
    rng = np.random.default_rng(2)
    nx = len(files["isa"].states)
    x = rng.normal(size=(3, 5, nx)) * 0.1
    u = {k: rng.normal(size=5) * 0.05 for k in ("de", "da", "dr", "alpha", "theta", "q")}
    u |= {"vtas": np.full(5, 70.0), "h": np.full(5, h)}
    c = dict(AIRCRAFT)
    m_isa, m_rho = files["isa"], files["rho"]
    p = {k: v + 0.1 for k, v in m_isa.values().items()}
    ui = m_isa.input_signals(u) | m_isa.input_fn(m_isa.input_signals(u), c)
    ur = m_rho.input_signals(u) | m_rho.input_fn(m_rho.input_signals(u), c)
    np.testing.assert_allclose(m_isa.state_fn(x, ui, p, c), m_rho.state_fn(x, ur, p, c),
                               rtol=1e-12)  # fmt: skip


def test_examples_in_docs_load(tmp_path):
    """Every TOML example of docs/models.md is a valid model file."""
    import re

    from analysis.estimation import load_model_file

    blocks = re.findall(r"```toml\n(.*?)```", (ROOT / "docs" / "models.md").read_text(), re.S)
    assert len(blocks) >= 2
    for i, text in enumerate(blocks):
        path = tmp_path / f"example{i}.toml"
        path.write_text(text, encoding="utf-8")
        assert load_model_file(path).model.free
