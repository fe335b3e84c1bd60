"""Equation-error forms of the nondimensional model files (``aero.py``): measured
coefficients from the accelerations and smoothed angular accelerations, regressors from the
file's terms (Klein & Morelli 2006, ch. 5)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from analysis.estimation.models.base import Regression, SignalView

if TYPE_CHECKING:
    from analysis.estimation.models.aero import _Setup

Fn = Callable[[SignalView, Mapping[str, float]], np.ndarray]


def _regressor(s: _Setup, reg: str) -> Fn:
    length = s.length

    def rate(ch: str) -> Fn:
        def f(sig, c):
            den = sig["v_ref"] if s.over_v0 else 2.0 * sig["vtas"]
            return sig[ch] * c[length] / den

        return f

    if reg == "1":
        return lambda sig, c: np.ones_like(sig["vtas"])
    if reg in ("qhat", "phat", "rhat"):
        return rate(reg[0])
    if reg == "Vhat":
        return lambda sig, c: s.vhat(sig["vtas"], sig["v_ref"])
    if reg == "alphadot_hat":
        return lambda sig, c: (
            sig.dot("alpha") * c["cbar"] / (sig["v_ref"] if s.over_v0 else 2.0 * sig["vtas"])
        )
    return lambda sig, c: sig[reg]


def _opt(sig: SignalView, name: str) -> np.ndarray | float:
    return sig.get(name, 0.0)


def regressions(s: _Setup) -> tuple[Regression, ...]:
    """CL, CD, Cm (CD with a longitudinal structure only) or CY, Cl, Cn from the measured
    accelerations (see ``_targets``)."""
    targets = _targets(s)
    out = []
    for coef, terms in s.spec.coefficients.items():
        if coef == "CD" and s.spec.structure == "short_period":
            continue  # no ax channel in a short period: CD only enters az
        regs = {n: _regressor(s, r) for n, r in terms.items()}
        out.append(Regression(coef, targets[coef], regs))
    return tuple(out)


def _targets(s: _Setup) -> dict[str, Fn]:
    """Measured coefficients: CX = (m ax - T cos tilt)/(qbar S), CZ = (m az + T sin tilt)/
    (qbar S), CL = -CZ cos alpha + CX sin alpha (CX 0 without an ax channel), CD = -CX cos alpha
    - CZ sin alpha, Cm = (Iy q' + (Ix - Iz) p r + Ixz (p^2 - r^2) - arm T)/(qbar S cbar) (the
    inertia coupling only when Ix and Iz are known), CY = m ay/(qbar S),
    Cl = (Ix p' - Ixz (r' + p q) + (Iz - Iy) q r)/(qbar S b),
    Cn = (Iz r' - Ixz (p' - q r) + (Iy - Ix) p q)/(qbar S b); rate derivatives smoothed."""
    tf, tmom = s.spec.thrust_force, s.spec.thrust_moment

    def qs(sig, c):
        return s.qbar_in(sig) * c["s"]

    def thrust(sig):
        return sig["thrust"] if "thrust" in sig and (tf or tmom) else 0.0

    def cx(sig, c):
        tilt = c["thrust_tilt"] if tf else 0.0
        return (c["mass"] * sig["ax"] - thrust(sig) * np.cos(tilt) * tf) / qs(sig, c)

    def cz(sig, c):
        tilt = c["thrust_tilt"] if tf else 0.0
        return (c["mass"] * sig["az"] + thrust(sig) * np.sin(tilt) * tf) / qs(sig, c)

    def lift(sig, c):
        c = s.consts(c)
        a = sig["alpha"]
        x = cx(sig, c) if "ax" in sig else 0.0
        return -cz(sig, c) * np.cos(a) + x * np.sin(a)

    def drag(sig, c):
        c = s.consts(c)
        a = sig["alpha"]
        return -cx(sig, c) * np.cos(a) - cz(sig, c) * np.sin(a)

    def pitch(sig, c):
        c = s.consts(c)
        num = c["iy"] * sig.dot("q")
        if "p" in sig or "r" in sig:
            p, r = _opt(sig, "p"), _opt(sig, "r")
            ix, iz = c.get("ix", np.nan), c.get("iz", np.nan)
            if np.isfinite(ix) and np.isfinite(iz):
                num = num + (ix - iz) * p * r
            num = num + c.get("ixz", 0.0) * (p**2 - r**2)
        if tmom:
            num = num - thrust(sig) * c["thrust_arm"]
        return num / (qs(sig, c) * c["cbar"])

    def side(sig, c):
        c = s.consts(c)
        return c["mass"] * sig["ay"] / qs(sig, c)

    def roll(sig, c):
        c = s.consts(c)
        p, q, r = sig["p"], _opt(sig, "q"), sig["r"]
        num = c["ix"] * sig.dot("p") - c["ixz"] * (sig.dot("r") + p * q)
        num = num + (c["iz"] - c["iy"]) * q * r
        return num / (qs(sig, c) * c["b"])

    def yaw(sig, c):
        c = s.consts(c)
        p, q, r = sig["p"], _opt(sig, "q"), sig["r"]
        num = c["iz"] * sig.dot("r") - c["ixz"] * (sig.dot("p") - q * r)
        num = num + (c["iy"] - c["ix"]) * p * q
        return num / (qs(sig, c) * c["b"])

    return {"CL": lift, "CD": drag, "Cm": pitch, "CY": side, "Cl": roll, "Cn": yaw}
