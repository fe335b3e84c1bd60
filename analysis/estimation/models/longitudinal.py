"""Built-in longitudinal models in nondimensional derivatives (DOMAIN.md section 6).

Short period: states (alpha [rad], q [rad/s]); full longitudinal: (V [m/s], alpha, theta [rad],
q). Dynamic pressure qbar [Pa] and airspeed V [m/s] come per sample from the data (or are held
at trim by the estimator's ``constant_inputs``); thrust [N] is an input when present (else 0),
along a line tilted ``thrust_tilt`` [rad] above the body x axis. Equations as in Klein &
Morelli (2006) section 3.6 and Jategaonkar (2015) section 3.4.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from analysis.estimation.errors import EstimationError
from analysis.estimation.models import _common as cm
from analysis.estimation.models.base import Model, Parameter, Regression

LONG_CONSTANTS = ("s", "cbar", "mass", "iy", "g", "thrust_tilt")
_SP_TERMS = (("CL0", "Cm0"), ("CLa", "Cma"), ("CLq", "Cmq"), ("CLde", "Cmde"))
_SP_OUTPUTS = {"alpha": "rad", "q": "rad/s", "az": "m/s^2", "qdot": "rad/s^2", "nz": "1"}


def _aero_long(alpha, qhat, de, p, dv=0.0):
    cl = cm.lin(p, "CL0", (("CLa", alpha), ("CLq", qhat), ("CLde", de), ("CLV", dv)))
    cd = cm.lin(p, "CD0", (("CDa", alpha), ("CDde", de), ("CDV", dv)))
    cmo = cm.lin(p, "Cm0", (("Cma", alpha), ("Cmq", qhat), ("Cmde", de), ("CmV", dv)))
    return cl, cd, cmo


def _common_params(alpha_dot: bool, speed_terms: bool, drag: bool) -> list[Parameter]:
    ps = [
        Parameter("CL0", "1", 0.2, description="lift at zero alpha"),
        Parameter("CLa", "1/rad", 5.0, description="lift-curve slope"),
        Parameter("CLq", "1/rad", 0.0, "absent", description="lift due to pitch rate"),
        Parameter("CLde", "1/rad", 0.3, description="lift due to elevator"),
        Parameter("CD0", "1", 0.03, "free" if drag else "absent", description="drag at zero alpha"),
        Parameter("CDa", "1/rad", 0.2, "free" if drag else "absent", description="drag slope"),
        Parameter("CDde", "1/rad", 0.0, "absent", description="drag due to elevator"),
        Parameter("Cm0", "1", 0.0, description="pitching moment at zero alpha"),
        Parameter("Cma", "1/rad", -0.5, description="pitch stiffness"),
        Parameter("Cmq", "1/rad", -10.0, description="pitch damping"),
        Parameter("Cmde", "1/rad", -1.0, description="elevator effectiveness"),
        Parameter(
            "Cmadot", "1/rad", 0.0, "free" if alpha_dot else "absent", description="alpha-dot term"
        ),
    ]
    st = "free" if speed_terms else "absent"
    ps += [
        Parameter("CLV", "1", 0.0, st, description="lift due to (V - Vref)/Vref"),
        Parameter("CDV", "1", 0.0, st, description="drag due to (V - Vref)/Vref"),
        Parameter("CmV", "1", 0.0, st, description="moment due to (V - Vref)/Vref"),
    ]
    return ps


def _long_regressions(alpha_dot: bool, speed: bool) -> tuple[Regression, ...]:
    lift = {
        "CL0": cm.one,
        "CLa": cm.channel("alpha"),
        "CLq": cm.rate_hat("q", "cbar"),
        "CLde": cm.channel("de"),
    }
    drag = {"CD0": cm.one, "CDa": cm.channel("alpha"), "CDde": cm.channel("de")}
    mom = {
        "Cm0": cm.one,
        "Cma": cm.channel("alpha"),
        "Cmq": cm.rate_hat("q", "cbar"),
        "Cmde": cm.channel("de"),
        "Cmadot": cm.alphadot_hat,
    }
    if speed:

        def dv(sig, c):
            return (sig["vtas"] - sig["v_ref"]) / sig["v_ref"]

        lift["CLV"] = drag["CDV"] = mom["CmV"] = dv
    return (
        Regression("CL", cm.measured_cl_lift, lift),
        Regression("CD", cm.measured_cd, drag),
        Regression("Cm", cm.measured_cm, mom),
    )


def short_period(
    *,
    outputs: Sequence[str] = ("alpha", "q"),
    alpha_dot: bool = False,
    gravity: str = "attitude",
) -> Model:
    """Short-period model, states (alpha, q), outputs from alpha, q, az, qdot, nz.

    alpha' = q - qbar S/(m V) CL + g/V (cos phi cos theta cos alpha + sin theta sin alpha)
             - T sin(alpha + sigma_T)/(m V)
    q'     = qbar S cbar / Iy Cm,  az = (-qbar S (CL cos alpha + CD sin alpha) - T sin sigma_T)/m
    ``gravity="attitude"`` takes theta (required) and phi (optional, 0) from the data;
    ``"level"`` assumes zero flight-path angle, wings level (gravity term g/V).
    ``alpha_dot`` frees Cmadot (Cm term alpha' cbar/(2V)).
    """
    outputs = tuple(outputs)
    bad = [o for o in outputs if o not in _SP_OUTPUTS]
    if bad:
        raise EstimationError(
            f"short_period: unknown output(s) {bad}; choose from {list(_SP_OUTPUTS)}"
        )
    if gravity not in ("attitude", "level"):
        raise EstimationError("short_period: gravity must be 'attitude' or 'level'")
    use_att = gravity == "attitude"

    def derived(u, c):
        """Input-only factors of the state equations (per sample; see Model.input_fn)."""
        v, qbar, thrust = u["vtas"], u["qbar"], u["thrust"]
        mv = c["mass"] * v
        d = {
            "_sp_kq": c["cbar"] / (2.0 * v),
            "_sp_k1": qbar * c["s"] / mv,
            "_sp_k2": qbar * c["s"] * c["cbar"] / c["iy"],
            "_sp_gv": c["g"] / v,
            "_sp_tmv": thrust / mv,
        }
        if use_att:
            ph, th_ = u["phi"], u["theta"]
            d["_sp_cc"] = np.cos(ph) * np.cos(th_)
            d["_sp_st"] = np.sin(th_)
        return d

    def f(x, u, p, c):
        if "_sp_k1" not in u:
            u = {**u, **derived(u, c)}
        alpha, q = x[..., 0], x[..., 1]
        kq = u["_sp_kq"]
        qhat = q * kq
        de = u["de"]
        cl = cm.lin(p, "CL0", (("CLa", alpha), ("CLq", qhat), ("CLde", de)))
        cmo = cm.lin(p, "Cm0", (("Cma", alpha), ("Cmq", qhat), ("Cmde", de)))
        adot = q - u["_sp_k1"] * cl
        gv = u["_sp_gv"]
        if use_att:
            adot = adot + gv * (u["_sp_cc"] * np.cos(alpha) + u["_sp_st"] * np.sin(alpha))
        else:
            adot = adot + gv
        tmv = u["_sp_tmv"]
        if not (tmv.__class__ is float and tmv == 0.0):
            adot = adot - tmv * np.sin(alpha + c["thrust_tilt"])
        cmadot = p["Cmadot"]
        if not (cmadot.__class__ is float and cmadot == 0.0):
            cmo = cmo + cmadot * kq * adot
        out = np.empty(np.shape(adot) + (2,))
        out[..., 0] = adot
        out[..., 1] = cmo * u["_sp_k2"]
        return out

    def h(x, xdot, u, p, c):
        alpha, q = x[..., 0], x[..., 1]
        cols = []
        for o in outputs:
            if o == "alpha":
                cols.append(alpha)
            elif o == "q":
                cols.append(q)
            elif o == "qdot":
                cols.append(xdot[..., 1])
            else:
                v, qbar, de = u["vtas"], u["qbar"], u["de"]
                qhat = q * c["cbar"] / (2.0 * v)
                cl, cd, _ = _aero_long(alpha, qhat, de, p)
                az = (
                    -qbar * c["s"] * (cl * np.cos(alpha) + cd * np.sin(alpha))
                    - u["thrust"] * np.sin(c["thrust_tilt"])
                ) / c["mass"]
                cols.append(az if o == "az" else -az / c["g"])
        return cm.stack_last(*cols)

    optional: dict[str, object] = {"thrust": 0.0}
    inputs = ["de", "qbar", "vtas"]
    if use_att:
        inputs.append("theta")
        optional["phi"] = 0.0
    params = [
        p for p in _common_params(alpha_dot, False, False) if p.name not in ("CLV", "CDV", "CmV")
    ]
    params += [
        Parameter("CLV", "1", 0.0, "absent"),
        Parameter("CDV", "1", 0.0, "absent"),
        Parameter("CmV", "1", 0.0, "absent"),
    ]
    regs = tuple(r for r in _long_regressions(alpha_dot, False) if r.name != "CD")
    return Model(
        name="short_period",
        states=("alpha", "q"),
        state_channels=("alpha", "q"),
        outputs=outputs,
        inputs=tuple(inputs),
        parameters=tuple(params),
        state_fn=f,
        output_fn=h,
        constants=LONG_CONSTANTS,
        optional_inputs=optional,
        regressions=regs,
        output_units=tuple(_SP_OUTPUTS[o] for o in outputs),
        description="longitudinal short period, nondimensional derivatives",
        input_fn=derived,
    )


_LONG_OUTPUTS = {
    "vtas": "m/s",
    "alpha": "rad",
    "theta": "rad",
    "q": "rad/s",
    "ax": "m/s^2",
    "az": "m/s^2",
    "qdot": "rad/s^2",
}


def longitudinal(
    *,
    outputs: Sequence[str] = ("vtas", "alpha", "theta", "q", "ax", "az"),
    alpha_dot: bool = False,
    speed_terms: bool = False,
    v_ref: float | None = None,
) -> Model:
    """Full longitudinal model, states (V, alpha, theta, q), wings level, beta = 0.

    V'     = (-qbar S CD + T cos(alpha + sigma_T))/m - g sin(theta - alpha)
    alpha' = (-qbar S CL - T sin(alpha + sigma_T))/(m V) + q + g/V cos(theta - alpha)
    theta' = q,   q' = qbar S cbar Cm / Iy
    with qbar = rho V^2/2, rho = 2 qbar_meas / V_meas^2 per sample. Speed terms use
    (V - Vref)/Vref with Vref = ``v_ref`` [m/s] or the maneuver's first airspeed sample.
    """
    outputs = tuple(outputs)
    bad = [o for o in outputs if o not in _LONG_OUTPUTS]
    if bad:
        raise EstimationError(
            f"longitudinal: unknown output(s) {bad}; choose from {list(_LONG_OUTPUTS)}"
        )

    def aero(x, u, p, c):
        v, alpha, q = x[..., 0], x[..., 1], x[..., 3]
        rho = 2.0 * u["qbar"] / u["vtas"] ** 2
        qbar = 0.5 * rho * v**2
        qhat = q * c["cbar"] / (2.0 * v)
        dv = (v - u["v_ref"]) / u["v_ref"]
        cl, cd, cmo = _aero_long(alpha, qhat, u["de"], p, dv)
        return v, alpha, q, qbar, cl, cd, cmo

    def f(x, u, p, c):
        v, alpha, q, qbar, cl, cd, cmo = aero(x, u, p, c)
        theta = x[..., 2]
        m, s, g, thrust, sig = c["mass"], c["s"], c["g"], u["thrust"], c["thrust_tilt"]
        vdot = (-qbar * s * cd + thrust * np.cos(alpha + sig)) / m - g * np.sin(theta - alpha)
        adot = (
            (-qbar * s * cl - thrust * np.sin(alpha + sig)) / (m * v)
            + q
            + g / v * np.cos(theta - alpha)
        )
        cmt = cmo + p["Cmadot"] * adot * c["cbar"] / (2.0 * v)
        qdot = qbar * s * c["cbar"] / c["iy"] * cmt
        return cm.stack_last(vdot, adot, q, qdot)

    def h(x, xdot, u, p, c):
        v, alpha, q, qbar, cl, cd, _ = aero(x, u, p, c)
        cols = []
        for o in outputs:
            idx = {"vtas": 0, "alpha": 1, "theta": 2, "q": 3}.get(o)
            if idx is not None:
                cols.append(x[..., idx])
            elif o == "qdot":
                cols.append(xdot[..., 3])
            else:
                cx = -cd * np.cos(alpha) + cl * np.sin(alpha)
                cz = -cl * np.cos(alpha) - cd * np.sin(alpha)
                t, sig, m = u["thrust"], c["thrust_tilt"], c["mass"]
                if o == "ax":
                    cols.append((qbar * c["s"] * cx + t * np.cos(sig)) / m)
                else:
                    cols.append((qbar * c["s"] * cz - t * np.sin(sig)) / m)
        return cm.stack_last(*cols)

    def vref_default(sig: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.full_like(sig["vtas"], sig["vtas"][0] if v_ref is None else v_ref)

    optional = {"thrust": 0.0, "v_ref": vref_default if v_ref is None else float(v_ref)}
    return Model(
        name="longitudinal",
        states=("V", "alpha", "theta", "q"),
        state_channels=("vtas", "alpha", "theta", "q"),
        outputs=outputs,
        inputs=("de", "qbar", "vtas"),
        parameters=tuple(_common_params(alpha_dot, speed_terms, True)),
        state_fn=f,
        output_fn=h,
        constants=LONG_CONSTANTS,
        optional_inputs=optional,
        regressions=_long_regressions(alpha_dot, speed_terms),
        output_units=tuple(_LONG_OUTPUTS[o] for o in outputs),
        description="full longitudinal (V, alpha, theta, q), nondimensional derivatives",
    )
