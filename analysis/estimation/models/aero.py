"""Nondimensional aircraft models built from a model file (structures short_period,
longitudinal, lateral; format in docs/models.md).

The equations of motion are fixed per structure; the file chooses the aerodynamic terms
(coefficient = sum of parameter x regressor), the rate and speed normalisation, the dynamic
pressure, the thrust terms and the constants. Equations as in Klein & Morelli (2006) section
3.6 and Jategaonkar (2015) section 3.4:

short period (alpha, q), V and qbar from the data:
    alpha' = q - qbar S/(m V) CL + g/V (cos phi cos theta cos alpha + sin theta sin alpha)
             - T sin(alpha + tilt)/(m V)          (gravity = "level": + g/V)
    q'     = (qbar S cbar Cm + arm T) / Iy
longitudinal (V, alpha, theta, q), wings level, qbar = rho V^2 / 2:
    V'     = (-qbar S CD + T cos(alpha + tilt))/m - g sin(theta - alpha)
    alpha' = (-qbar S CL - T sin(alpha + tilt))/(m V) + q + g/V cos(theta - alpha)
    theta' = q,   q' = (qbar S cbar Cm + arm T) / Iy
lateral (beta, p, r, phi), alpha, theta (and q, default 0) from the data:
    beta' = qbar S/(m V) CY + p sin(alpha) - r cos(alpha) + g/V cos(theta) sin(phi)
    Ix p' - Ixz r' = qbar S b Cl + Ixz p q - (Iz - Iy) q r
    Iz r' - Ixz p' = qbar S b Cn - Ixz q r - (Iy - Ix) p q
    phi'  = p + tan(theta) (q sin(phi) + r cos(phi))
Outputs: az = (-qbar S (CL cos alpha + CD sin alpha) - T sin tilt)/m, nz = -az/g,
ax = (qbar S (CL sin alpha - CD cos alpha) + T cos tilt)/m, ay = qbar S CY / m.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from analysis.estimation.models import _common as cm
from analysis.estimation.models.aero_ee import regressions
from analysis.estimation.models.base import Model, Parameter
from analysis.estimation.models.spec import OUTPUTS, REGRESSORS, ModelSpec

G0 = 9.80665
_LONG = ("short_period", "longitudinal")
_STATES = {
    "short_period": (("alpha", "q"), ("alpha", "q")),
    "longitudinal": (("V", "alpha", "theta", "q"), ("vtas", "alpha", "theta", "q")),
    "lateral": (("beta", "p", "r", "phi"), ("beta", "p", "r", "phi")),
}
_DESCRIPTION = {
    "short_period": "longitudinal short period, nondimensional derivatives",
    "longitudinal": "full longitudinal (V, alpha, theta, q), nondimensional derivatives",
    "lateral": "lateral-directional (beta, p, r, phi), nondimensional derivatives",
}


def _is_zero(v: object) -> bool:
    return v.__class__ is float and v == 0.0


def _coef(p: Mapping[str, object], terms: tuple[tuple[str, str | None], ...], r):
    """sum p[name] * r[reg] over the terms (reg None: the parameter alone); terms whose
    parameter is the float 0.0 (absent) are skipped."""
    acc = None
    for name, reg in terms:
        v = p[name]
        if v.__class__ is float and v == 0.0:
            continue
        t = v if reg is None else v * r[reg]
        acc = t if acc is None else acc + t
    return 0.0 if acc is None else acc


def _parameters(spec: ModelSpec) -> tuple[tuple[Parameter, ...], tuple[str, ...]]:
    out, predicted = [], []
    for terms in spec.coefficients.values():
        for name, reg in terms.items():
            ps = spec.parameters.get(name)
            status = "free" if ps is None else ps.status
            if status == "predicted":
                predicted.append(name)
                status = "absent"
            unit = ps.unit if ps is not None and ps.unit else ("1" if reg in ("1", "Vhat")
                                                                else "1/rad")  # fmt: skip
            kw = {} if ps is None else {"lower": ps.lower, "upper": ps.upper,
                                        "description": ps.description}  # fmt: skip
            value = 0.0 if ps is None or ps.value is None else ps.value
            out.append(Parameter(name, unit, value, status, **kw))
    return tuple(out), tuple(predicted)


class _Setup:
    """What the equations of one model file need, worked out once."""

    def __init__(self, spec: ModelSpec) -> None:
        self.spec = spec
        st = spec.structure
        self.lateral = st == "lateral"
        self.length = "b" if self.lateral else "cbar"
        self.over_v0 = spec.rates.endswith("/V0")
        self.terms = {
            k: tuple((n, r) for n, r in spec.coefficients.get(k, {}).items() if r != "alphadot_hat")
            for k in (("CY", "Cl", "Cn") if self.lateral else ("CL", "CD", "Cm"))
        }
        self.sums = {  # for _coef: the constant term's regressor is None
            k: tuple((n, None if r == "1" else r) for n, r in t) for k, t in self.terms.items()
        }
        self.adot = {
            k: tuple(n for n, r in spec.coefficients.get(k, {}).items() if r == "alphadot_hat")
            for k in ("CL", "CD", "Cm")
        }
        self.adot_terms = self.adot["Cm"]
        regs = {r for t in spec.coefficients.values() for r in t.values()}
        special = REGRESSORS[st]  # a listed input of the same name stays the state
        self.channel_regs = tuple(r for r in spec.inputs if r in regs and r not in special)
        self.uses_v0 = self.over_v0 or "Vhat" in regs
        self.thrust = not self.lateral and (spec.thrust_force or spec.thrust_moment)
        inputs = list(spec.inputs)
        if spec.qbar_source == "measured":
            inputs.append("qbar")
        elif spec.qbar_source == "isa":
            inputs.append(spec.altitude_channel)
        inputs.append("vtas")
        if self.lateral:
            inputs += ["alpha", "theta"]
        elif st == "short_period" and spec.gravity == "attitude":
            inputs.append("theta")
        self.inputs = tuple(dict.fromkeys(inputs))
        optional: dict[str, object] = {}
        if self.thrust:
            optional["thrust"] = 0.0
        if st == "short_period" and spec.gravity == "attitude":
            optional["phi"] = 0.0
        if self.lateral:
            optional["q"] = 0.0
        if self.uses_v0:
            v0 = spec.v0
            optional["v_ref"] = float(v0) if v0 is not None else _first_airspeed
        self.optional = {k: v for k, v in optional.items() if k not in self.inputs}
        if self.lateral:
            consts = ["s", "b", "mass", "ix", "iy", "iz", "ixz", "g"]
        else:
            consts = ["s", "cbar", "mass", "iy", "g"]
            if spec.thrust_force:
                consts.append("thrust_tilt")
            if spec.thrust_moment:
                consts.append("thrust_arm")
        self.constants = tuple(consts)
        self.defaults = {"g": G0, **spec.constants}
        self._last: tuple[object, Mapping[str, float]] = (None, {})

    def consts(self, c: Mapping[str, float]) -> Mapping[str, float]:
        """``c`` with the model's constant defaults filled in (the last result is kept: the
        estimators pass the same mapping at every step)."""
        if c is self._last[0]:
            return self._last[1]
        merged = c if all(k in c for k in self.defaults) else {**self.defaults, **c}
        self._last = (c, merged)
        return merged

    def rho(self, u: Mapping[str, object]):
        """Air density [kg/m^3] per sample."""
        src = self.spec.qbar_source
        if src == "measured":
            return 2.0 * u["qbar"] / u["vtas"] ** 2
        if src == "constant":
            return self.spec.density
        from ftdb.atmosphere import density

        return density(u[self.spec.altitude_channel])

    def qbar_in(self, u: Mapping[str, object]):
        """Dynamic pressure [Pa] at the measured airspeed."""
        if self.spec.qbar_source == "measured":
            return u["qbar"]
        return 0.5 * self.rho(u) * u["vtas"] ** 2

    def vhat(self, v, v0):
        """The speed regressor: V/V0 or (V - V0)/V0."""
        return v / v0 if self.spec.speed == "V/V0" else (v - v0) / v0


def _first_airspeed(sig: Mapping[str, np.ndarray]) -> np.ndarray:
    """V0 default: the maneuver's first airspeed sample."""
    return np.full_like(sig["vtas"], sig["vtas"][0])


def build_aero_model(spec: ModelSpec) -> Model:
    """The Model of a nondimensional model file."""
    s = _Setup(spec)
    params, predicted = _parameters(spec)
    build = {"short_period": _short_period, "longitudinal": _longitudinal, "lateral": _lateral}
    f, h, derived, transform = build[spec.structure](s)
    states, channels = _STATES[spec.structure]
    return Model(
        name=spec.name,
        states=states,
        state_channels=channels,
        outputs=spec.outputs,
        inputs=s.inputs,
        parameters=params,
        state_fn=f,
        output_fn=h,
        constants=s.constants,
        optional_inputs=s.optional,
        regressions=regressions(s),
        output_units=tuple(OUTPUTS[spec.structure][o] for o in spec.outputs),
        description=spec.description or _DESCRIPTION[spec.structure],
        input_fn=derived,
        param_transform=transform,
        predicted=predicted,
        constant_defaults=s.defaults,
        regressors={n: r for terms in spec.coefficients.values() for n, r in terms.items()},
    )


def _adot_sum(p: Mapping[str, object], names: tuple[str, ...]):
    """Sum of the alpha-dot derivatives ``names`` (0.0 when all are absent)."""
    acc = 0.0
    for n in names:
        if not _is_zero(p[n]):
            acc = acc + p[n]
    return acc


def _with_adot(p, s: _Setup, cl, cd, adot_hat):
    """CL and CD with their alpha-dot terms (output equations)."""
    cla, cda = _adot_sum(p, s.adot["CL"]), _adot_sum(p, s.adot["CD"])
    if not _is_zero(cla):
        cl = cl + cla * adot_hat
    if not _is_zero(cda):
        cd = cd + cda * adot_hat
    return cl, cd


def _control_regs(s: _Setup, u: Mapping[str, object], r: dict[str, object]) -> dict[str, object]:
    for k in s.channel_regs:
        r[k] = u[k]
    return r


def _short_period(s: _Setup):
    att = s.spec.gravity == "attitude"
    tf, tmom = s.spec.thrust_force, s.spec.thrust_moment
    lift, drag, mom = s.sums["CL"], s.sums["CD"], s.sums["Cm"]
    adot_terms, outputs, cl_adot = s.adot_terms, s.spec.outputs, s.adot["CL"]
    chans, uses_v0 = s.channel_regs, s.uses_v0

    def derived(u, c):
        """Input-only factors of the state equations (per sample; see Model.input_fn)."""
        c = s.consts(c)
        v, qbar = u["vtas"], s.qbar_in(u)
        mv = c["mass"] * v
        d = {
            "_m_kr": c["cbar"] / (u["v_ref"] if s.over_v0 else 2.0 * v),
            "_m_k1": qbar * c["s"] / mv,
            "_m_k2": qbar * c["s"] * c["cbar"] / c["iy"],
            "_m_gv": c["g"] / v,
            "_m_qbar": qbar,
        }
        if s.uses_v0:
            d["_m_vhat"] = s.vhat(v, u["v_ref"])
        if tf:
            d["_m_tmv"] = u["thrust"] / mv
        if tmom:
            d["_m_tm"] = u["thrust"] * c["thrust_arm"] / c["iy"]
        if att:
            ph, th_ = u["phi"], u["theta"]
            d["_m_cc"] = np.cos(ph) * np.cos(th_)
            d["_m_st"] = np.sin(th_)
        return d

    def aero(x, u, p):
        alpha, q = x[..., 0], x[..., 1]
        r = {"alpha": alpha, "qhat": q * u["_m_kr"]}
        for k in chans:
            r[k] = u[k]
        if uses_v0:
            r["Vhat"] = u["_m_vhat"]
        return alpha, q, r

    def f(x, u, p, c):
        c = s.consts(c)
        if "_m_k1" not in u:
            u = {**u, **derived(u, c)}
        alpha, q = x[..., 0], x[..., 1]
        r = {"alpha": alpha, "qhat": q * u["_m_kr"]}
        for k in chans:
            r[k] = u[k]
        if uses_v0:
            r["Vhat"] = u["_m_vhat"]
        adot = q - u["_m_k1"] * _coef(p, lift, r)
        gv = u["_m_gv"]
        if att:
            adot = adot + gv * (u["_m_cc"] * np.cos(alpha) + u["_m_st"] * np.sin(alpha))
        else:
            adot = adot + gv
        if tf:
            tmv = u["_m_tmv"]
            if not (tmv.__class__ is float and tmv == 0.0):
                adot = adot - tmv * np.sin(alpha + c["thrust_tilt"])
        if cl_adot:
            cla = _adot_sum(p, cl_adot)
            if not _is_zero(cla):  # CL holds alpha': solve the implicit equation
                adot = adot / (1.0 + u["_m_k1"] * u["_m_kr"] * cla)
        cmo = _coef(p, mom, r)
        for n in adot_terms:
            v = p[n]
            if not (v.__class__ is float and v == 0.0):
                cmo = cmo + v * u["_m_kr"] * adot
        qdot = cmo * u["_m_k2"]
        if tmom:
            qdot = qdot + u["_m_tm"]
        out = np.empty(np.shape(adot) + (2,))
        out[..., 0] = adot
        out[..., 1] = qdot
        return out

    def h(x, xdot, u, p, c):
        c = s.consts(c)
        if "_m_k1" not in u:
            u = {**u, **derived(u, c)}
        alpha, q, r = aero(x, u, p)
        cols = []
        for o in outputs:
            if o == "alpha":
                cols.append(alpha)
            elif o == "q":
                cols.append(q)
            elif o == "qdot":
                cols.append(xdot[..., 1])
            else:
                cl, cd = _coef(p, lift, r), _coef(p, drag, r)
                cl, cd = _with_adot(p, s, cl, cd, xdot[..., 0] * u["_m_kr"])
                fz = -u["_m_qbar"] * c["s"] * (cl * np.cos(alpha) + cd * np.sin(alpha))
                if tf:
                    fz = fz - u["thrust"] * np.sin(c["thrust_tilt"])
                az = fz / c["mass"]
                cols.append(az if o == "az" else -az / c["g"])
        return cm.stack_last(*cols)

    return f, h, derived, None


def _longitudinal(s: _Setup):
    tf, tmom = s.spec.thrust_force, s.spec.thrust_moment
    lift, drag, mom = s.sums["CL"], s.sums["CD"], s.sums["Cm"]
    adot_terms, outputs, cl_adot = s.adot_terms, s.spec.outputs, s.adot["CL"]

    def derived(u, c):
        """Input-only factors (per sample; see Model.input_fn)."""
        c = s.consts(c)
        d = {"_m_rho": s.rho(u) * np.ones_like(u["vtas"])}
        if s.over_v0:
            d["_m_kr"] = c["cbar"] / u["v_ref"]
        if tmom:
            d["_m_tm"] = u["thrust"] * c["thrust_arm"] / c["iy"]
        return d

    def aero(x, u, p, c):
        if "_m_rho" not in u:
            u = {**u, **derived(u, c)}
        v, alpha, q = x[..., 0], x[..., 1], x[..., 3]
        qbar = 0.5 * u["_m_rho"] * v**2
        kr = u["_m_kr"] if s.over_v0 else c["cbar"] / (2.0 * v)
        r = _control_regs(s, u, {"alpha": alpha, "qhat": q * kr})
        if s.uses_v0:
            r["Vhat"] = s.vhat(v, u["v_ref"])
        cl, cd, cmo = _coef(p, lift, r), _coef(p, drag, r), _coef(p, mom, r)
        return u, v, alpha, q, qbar, kr, cl, cd, cmo

    def thrust(u):
        return u["thrust"] if tf else 0.0

    def f(x, u, p, c):
        c = s.consts(c)
        u, v, alpha, q, qbar, kr, cl, cd, cmo = aero(x, u, p, c)
        theta = x[..., 2]
        m, sw, g, t = c["mass"], c["s"], c["g"], thrust(u)
        sig = c["thrust_tilt"] if tf else 0.0
        adot = (-qbar * sw * cl - t * np.sin(alpha + sig)) / (m * v) + q
        adot = adot + g / v * np.cos(theta - alpha)
        cla = _adot_sum(p, cl_adot) if cl_adot else 0.0
        if not _is_zero(cla):  # CL holds alpha': solve the implicit equation
            adot = adot / (1.0 + qbar * sw / (m * v) * kr * cla)
        cda = _adot_sum(p, s.adot["CD"]) if s.adot["CD"] else 0.0
        if not _is_zero(cda):
            cd = cd + cda * adot * kr
        vdot = (-qbar * sw * cd + t * np.cos(alpha + sig)) / m - g * np.sin(theta - alpha)
        for n in adot_terms:
            cmo = cmo + p[n] * adot * kr
        qdot = qbar * sw * c["cbar"] / c["iy"] * cmo
        if tmom:
            qdot = qdot + u["_m_tm"]
        return cm.stack_last(vdot, adot, q, qdot)

    def h(x, xdot, u, p, c):
        c = s.consts(c)
        u, v, alpha, q, qbar, kr, cl, cd, _ = aero(x, u, p, c)
        cl, cd = _with_adot(p, s, cl, cd, xdot[..., 1] * kr)
        cols = []
        t, sig = thrust(u), (c["thrust_tilt"] if tf else 0.0)
        for o in outputs:
            idx = {"vtas": 0, "alpha": 1, "theta": 2, "q": 3}.get(o)
            if idx is not None:
                cols.append(x[..., idx])
            elif o == "qdot":
                cols.append(xdot[..., 3])
            elif o == "ax":
                cx = -cd * np.cos(alpha) + cl * np.sin(alpha)
                cols.append((qbar * c["s"] * cx + t * np.cos(sig)) / c["mass"])
            else:
                cz = -cl * np.cos(alpha) - cd * np.sin(alpha)
                cols.append((qbar * c["s"] * cz - t * np.sin(sig)) / c["mass"])
        return cm.stack_last(*cols)

    return f, h, derived, None


def _lateral(s: _Setup):
    coefs = ("CY", "Cl", "Cn")
    cols = tuple(dict.fromkeys(r for k in coefs for _, r in s.terms[k]))
    slots = tuple((n, cols.index(r), i) for i, k in enumerate(coefs) for n, r in s.terms[k])
    outputs = s.spec.outputs

    def transform(p):
        """Adds p["_theta"]: the derivatives as a (nb, regressors, 3) matrix (CY, Cl, Cn)."""
        nb = max((np.size(v) for v in p.values() if isinstance(v, np.ndarray)), default=1)
        th = np.zeros((nb, len(cols), 3))
        for n, j, i in slots:
            v = p[n]
            th[:, j, i] += np.reshape(v, -1) if isinstance(v, np.ndarray) else v
        out = dict(p)
        out["_theta"] = th
        return out

    def derived(u, c):
        """Input-only factors of the state equations (per sample; see Model.input_fn)."""
        c = s.consts(c)
        v, qbar, alpha, theta = u["vtas"], s.qbar_in(u), u["alpha"], u["theta"]
        ix, iz, ixz = c["ix"], c["iz"], c["ixz"]
        qsb = qbar * c["s"] * c["b"]
        d = {
            "_m_kr": c["b"] / (u["v_ref"] if s.over_v0 else 2.0 * v),
            "_m_ky": qbar * c["s"] / (c["mass"] * v),
            "_m_qbar": qbar,
            "_m_sa": np.sin(alpha),
            "_m_ca": np.cos(alpha),
            "_m_gct": c["g"] / v * np.cos(theta),
            "_m_tt": np.tan(theta),
            "_m_qsb": qsb,
        }
        if s.uses_v0:
            d["_m_vhat"] = s.vhat(v, u["v_ref"])
        if ixz == 0.0:
            d["_m_lp"], d["_m_nr"] = qsb / ix, qsb / iz
        return d

    special = {r: cols.index(r) for r in ("1", "beta", "phat", "rhat", "Vhat") if r in cols}
    j1, jb, jp, jr, jv = (special.get(r) for r in ("1", "beta", "phat", "rhat", "Vhat"))
    channels = tuple((j, r) for j, r in enumerate(cols) if r not in special)
    ncol = len(cols)

    def coefficients(x, u, p):
        th = p["_theta"] if "_theta" in p else transform(p)["_theta"]
        k = u["_m_kr"]
        reg = np.empty(x.shape[:-1] + (ncol,))
        if j1 is not None:
            reg[..., j1] = 1.0
        if jb is not None:
            reg[..., jb] = x[..., 0]
        if jp is not None:
            reg[..., jp] = k * x[..., 1]
        if jr is not None:
            reg[..., jr] = k * x[..., 2]
        if jv is not None:
            reg[..., jv] = u["_m_vhat"]
        for j, name in channels:
            reg[..., j] = u[name]
        co = (reg[:, None, :] @ th)[:, 0, :] if reg.ndim == 2 else reg @ th
        return co[..., 0], co[..., 1], co[..., 2]

    def f(x, u, p, c):
        c = s.consts(c)
        if "_m_kr" not in u:
            u = {**u, **derived(u, c)}
        pr, r, phi = x[..., 1], x[..., 2], x[..., 3]
        cy, cl, cn = coefficients(x, u, p)
        q = u["q"]
        q_on = not (q.__class__ is float and q == 0.0)
        bdot = u["_m_ky"] * cy + u["_m_sa"] * pr - u["_m_ca"] * r + u["_m_gct"] * np.sin(phi)
        ix, iy, iz, ixz = c["ix"], c["iy"], c["iz"], c["ixz"]
        if ixz == 0.0 and not q_on:
            pdot = u["_m_lp"] * cl
            rdot = u["_m_nr"] * cn
        else:
            lb = u["_m_qsb"] * cl
            nb = u["_m_qsb"] * cn
            if q_on:
                lb = lb + (ixz * q) * pr - ((iz - iy) * q) * r
                nb = nb - (ixz * q) * r - ((iy - ix) * q) * pr
            if ixz == 0.0:
                pdot = lb / ix
                rdot = nb / iz
            else:
                det = ix * iz - ixz**2
                pdot = (iz / det) * lb + (ixz / det) * nb
                rdot = (ixz / det) * lb + (ix / det) * nb
        if q_on:
            phidot = pr + u["_m_tt"] * (q * np.sin(phi) + r * np.cos(phi))
        else:
            phidot = pr + u["_m_tt"] * (r * np.cos(phi))
        out = np.empty(np.shape(bdot) + (4,))
        out[..., 0] = bdot
        out[..., 1] = pdot
        out[..., 2] = rdot
        out[..., 3] = phidot
        return out

    def h(x, xdot, u, p, c):
        c = s.consts(c)
        if "_m_kr" not in u:
            u = {**u, **derived(u, c)}
        out = []
        for o in outputs:
            idx = {"beta": 0, "p": 1, "r": 2, "phi": 3}.get(o)
            if idx is not None:
                out.append(x[..., idx])
            elif o == "pdot":
                out.append(xdot[..., 1])
            elif o == "rdot":
                out.append(xdot[..., 2])
            else:
                cy = coefficients(x, u, p)[0]
                out.append(u["_m_qbar"] * c["s"] * cy / c["mass"])
        return cm.stack_last(*out)

    return f, h, derived, transform
