"""Helpers shared by the built-in nondimensional models (DOMAIN.md sections 5 and 6)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from analysis.estimation.models.base import SignalView


def stack_last(*cols) -> np.ndarray:
    """Columns stacked along a new last axis (faster than np.stack for small arrays)."""
    shapes = [np.shape(c) for c in cols]
    shape = shapes[0]
    if any(sh != shape for sh in shapes):
        shape = np.broadcast_shapes(*shapes)
    out = np.empty(shape + (len(cols),))
    for i, c in enumerate(cols):
        out[..., i] = c
    return out


def lin(p, const: str, terms) -> np.ndarray | float:
    """p[const] + sum p[name] * x over (name, x) in ``terms``, skipping terms whose parameter is
    the float 0.0 (absent), which keeps the per-step cost of the built-in models low."""
    acc = p[const]
    for name, x in terms:
        v = p[name]
        if v.__class__ is float and v == 0.0:
            continue
        acc = acc + v * x
    return acc


def one(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """Constant regressor (bias term)."""
    return np.ones_like(sig["qbar"])


def channel(name: str):
    """Regressor equal to a measured channel."""

    def f(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
        return sig[name]

    f.__name__ = name
    return f


def rate_hat(name: str, length: str):
    """Nondimensional rate: rate * length / (2 V) (length = 'cbar' or 'b')."""

    def f(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
        return sig[name] * c[length] / (2.0 * sig["vtas"])

    f.__name__ = name + "hat"
    return f


def alphadot_hat(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """Nondimensional angle-of-attack rate: smoothed alpha' cbar / (2 V)."""
    return sig.dot("alpha") * c["cbar"] / (2.0 * sig["vtas"])


def _thrust(sig: SignalView) -> np.ndarray:
    return sig["thrust"] if "thrust" in sig else np.zeros_like(sig["qbar"])


def measured_cx(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """CX = (m ax - T cos sigma_T) / (qbar S)."""
    return (c["mass"] * sig["ax"] - _thrust(sig) * np.cos(c["thrust_tilt"])) / (
        sig["qbar"] * c["s"]
    )


def measured_cz(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """CZ = (m az + T sin sigma_T) / (qbar S)."""
    return (c["mass"] * sig["az"] + _thrust(sig) * np.sin(c["thrust_tilt"])) / (
        sig["qbar"] * c["s"]
    )


def measured_cl_lift(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """Lift coefficient CL = -CZ cos(alpha) + CX sin(alpha) (CX taken 0 without an ax channel)."""
    cz = measured_cz(sig, c)
    cx = measured_cx(sig, c) if "ax" in sig else 0.0
    a = sig["alpha"]
    return -cz * np.cos(a) + cx * np.sin(a)


def measured_cd(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """Drag coefficient CD = -CX cos(alpha) - CZ sin(alpha)."""
    a = sig["alpha"]
    return -measured_cx(sig, c) * np.cos(a) - measured_cz(sig, c) * np.sin(a)


def measured_cy(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """CY = m ay / (qbar S)."""
    return c["mass"] * sig["ay"] / (sig["qbar"] * c["s"])


def _opt(sig: SignalView, name: str) -> np.ndarray:
    return sig[name] if name in sig else np.zeros_like(sig["qbar"])


def measured_cm(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """Cm = (Iy q' + (Ix - Iz) p r + Ixz (p^2 - r^2)) / (qbar S cbar), q' smoothed."""
    p, r = _opt(sig, "p"), _opt(sig, "r")
    num = c["iy"] * sig.dot("q") + (c["ix"] - c["iz"]) * p * r + c["ixz"] * (p**2 - r**2)
    return num / (sig["qbar"] * c["s"] * c["cbar"])


def measured_cl_roll(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """Rolling-moment coefficient (Ix p' - Ixz (r' + p q) + (Iz - Iy) q r) / (qbar S b)."""
    p, q, r = sig["p"], _opt(sig, "q"), sig["r"]
    num = c["ix"] * sig.dot("p") - c["ixz"] * (sig.dot("r") + p * q) + (c["iz"] - c["iy"]) * q * r
    return num / (sig["qbar"] * c["s"] * c["b"])


def measured_cn(sig: SignalView, c: Mapping[str, float]) -> np.ndarray:
    """Yawing-moment coefficient (Iz r' - Ixz (p' - q r) + (Iy - Ix) p q) / (qbar S b)."""
    p, q, r = sig["p"], _opt(sig, "q"), sig["r"]
    num = c["iz"] * sig.dot("r") - c["ixz"] * (sig.dot("p") - q * r) + (c["iy"] - c["ix"]) * p * q
    return num / (sig["qbar"] * c["s"] * c["b"])
