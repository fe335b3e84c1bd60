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
from analysis.estimation.synthetic import AIRCRAFT, lateral_maneuver, short_period_maneuver

# last commit with the Python built-in models (analysis/estimation/models/longitudinal.py,
# lateral.py); the parity tests load them from there
REFERENCE = "a707f209bdda60da1c365df1a0572e1f881f2c25"
ROOT = Path(__file__).resolve().parents[1]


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


def _close(a: dict[str, float], b: dict[str, float], rel: float) -> None:
    assert a.keys() == b.keys()
    for k in a:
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
    assert new_m.parameter_names == old_m.parameter_names or set(new_m.parameter_names) == set(
        old_m.parameter_names
    )
    x = rng.normal(size=(4, 9, 4)) * 0.1 + np.array([60.0, 0.05, 0.05, 0.0])
    u = {k: rng.normal(size=9) * 0.1 for k in ("de", "thrust")}
    u |= {"vtas": 60 + rng.normal(size=9), "qbar": 2000 + rng.normal(size=9),
          "v_ref": np.full(9, 58.0)}  # fmt: skip
    p = {k: v + 0.1 * rng.normal() for k, v in new_m.values().items()}
    c = AIRCRAFT.as_dict()
    fn, fo = new_m.state_fn(x, u, p, c), old_m.state_fn(x, u, p, c)
    np.testing.assert_allclose(fn, fo, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(new_m.output_fn(x, fn, u, p, c), old_m.output_fn(x, fo, u, p, c),
                               rtol=1e-12, atol=1e-14)  # fmt: skip
    for pn in old_m.parameters:
        q = new_m.parameter(pn.name)
        assert (q.value, q.status, q.unit) == (pn.value, pn.status, pn.unit), pn.name
