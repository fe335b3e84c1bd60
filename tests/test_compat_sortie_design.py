"""The like-for-like comparison of benchmarks/compat_joint.py: the joint standard error under a
single check's assumptions (``_given_attitude(held=True)``) is the SE with the attitude biases
and the parameters that check held known, i.e. the inverse of the information with those rows
and columns removed (Gaussian conditioning; Schur complement), divided by the single's SE."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.compat_joint import _given_attitude  # noqa: E402

NAMES = ("alpha_scale", "beta_scale", "phi_bias", "theta_bias", "psi_bias", "vtas_scale")


def _result(seed: int) -> tuple[SimpleNamespace, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(40, len(NAMES)))
    info = a.T @ a  # correlated information matrix
    res = SimpleNamespace(covariance=np.linalg.inv(info),
                          covariance_names=tuple(f"{n}@campaign" for n in NAMES))  # fmt: skip
    return res, info


def _conditional_se(info: np.ndarray, name: str, fixed: set[str]) -> float:
    keep = [i for i, n in enumerate(NAMES) if n not in fixed]
    sub = np.linalg.inv(info[np.ix_(keep, keep)])
    return math.sqrt(sub[keep.index(NAMES.index(name)), keep.index(NAMES.index(name))])


def test_held_is_the_information_without_the_held_rows() -> None:
    res, info = _result(1)
    att = {"phi_bias", "theta_bias", "psi_bias"}
    # best single: (SE, theta, label, held): alpha_scale's check held beta_scale
    best = {"alpha_scale": (0.01, 0.0, "roller_coaster 3", ("beta_scale", "wind_d")),
            "beta_scale": (0.02, 0.0, "dutch_roll 5", ("vtas_scale",))}  # fmt: skip
    got = _given_attitude(res, best, ("alpha_scale", "beta_scale"), held=True)
    want_a = _conditional_se(info, "alpha_scale", att | {"beta_scale"}) / 0.01
    want_b = _conditional_se(info, "beta_scale", att | {"vtas_scale"}) / 0.02
    assert math.isclose(got["alpha_scale"], want_a, rel_tol=1e-9)
    assert math.isclose(got["beta_scale"], want_b, rel_tol=1e-9)
    # attitude only: larger (fewer held), and the unconditional SE larger still
    only = _given_attitude(res, best, ("alpha_scale",))
    assert math.isclose(only["alpha_scale"], _conditional_se(info, "alpha_scale", att) / 0.01,
                        rel_tol=1e-9)  # fmt: skip
    uncond = math.sqrt(res.covariance[0, 0]) / 0.01
    assert got["alpha_scale"] < only["alpha_scale"] < uncond
