"""Built-in lateral-directional model, states (beta, p, r, phi), nondimensional derivatives.

beta' = qbar S/(m V) CY + p sin(alpha) - r cos(alpha) + g/V cos(theta) sin(phi)
Ix p' - Ixz r' = qbar S b Cl + Ixz p q - (Iz - Iy) q r
Iz r' - Ixz p' = qbar S b Cn - Ixz q r - (Iy - Ix) p q
phi'  = p + tan(theta) (q sin(phi) + r cos(phi))
alpha, theta [rad] (required) and q [rad/s] (optional, 0) are inputs from the data; qbar [Pa]
and V [m/s] per sample. ay = qbar S CY / m. DOMAIN.md sections 5-6; Klein & Morelli (2006)
section 3.6; Jategaonkar (2015) section 3.4.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from analysis.estimation.errors import EstimationError
from analysis.estimation.models import _common as cm
from analysis.estimation.models.base import Model, Parameter, Regression

_OUTPUTS = {
    "beta": "rad",
    "p": "rad/s",
    "r": "rad/s",
    "phi": "rad",
    "ay": "m/s^2",
    "pdot": "rad/s^2",
    "rdot": "rad/s^2",
}

_DEFAULTS = {
    "CY": {"0": 0.0, "b": -0.5, "p": 0.0, "r": 0.3, "da": 0.0, "dr": 0.1},
    "Cl": {"0": 0.0, "b": -0.05, "p": -0.4, "r": 0.1, "da": -0.1, "dr": 0.01},
    "Cn": {"0": 0.0, "b": 0.08, "p": -0.03, "r": -0.15, "da": 0.0, "dr": -0.06},
}
_UNITS = {"0": "1", "b": "1/rad", "p": "1/rad", "r": "1/rad", "da": "1/rad", "dr": "1/rad"}


def lateral(
    *,
    outputs: Sequence[str] = ("beta", "p", "r", "phi", "ay"),
    absent: Sequence[str] = ("CYp", "CYda"),
) -> Model:
    """Lateral-directional model; ``absent`` names terms left out (default CYp, CYda)."""
    outputs = tuple(outputs)
    bad = [o for o in outputs if o not in _OUTPUTS]
    if bad:
        raise EstimationError(f"lateral: unknown output(s) {bad}; choose from {list(_OUTPUTS)}")

    suffixes = ("0", "b", "p", "r", "da", "dr")
    rows = ("CY", "Cl", "Cn")

    def transform(p):
        """Adds p["_theta"]: derivatives as a (nb, 6, 3) matrix (regressor x coefficient)."""
        nb = max((np.size(v) for v in p.values() if isinstance(v, np.ndarray)), default=1)
        th = np.empty((nb, 6, 3))
        for i, row in enumerate(rows):
            for j, t in enumerate(suffixes):
                v = p[row + t]
                th[:, j, i] = np.reshape(v, -1) if isinstance(v, np.ndarray) else v
        out = dict(p)
        out["_theta"] = th
        return out

    def derived(u, c):
        """Input-only factors of the state equations (per sample; see Model.input_fn)."""
        v, qbar, alpha, theta = u["vtas"], u["qbar"], u["alpha"], u["theta"]
        ix, iz, ixz = c["ix"], c["iz"], c["ixz"]
        qsb = qbar * c["s"] * c["b"]
        d = {
            "_lat_kb": c["b"] / (2.0 * v),
            "_lat_ky": qbar * c["s"] / (c["mass"] * v),
            "_lat_sa": np.sin(alpha),
            "_lat_ca": np.cos(alpha),
            "_lat_gct": c["g"] / v * np.cos(theta),
            "_lat_tt": np.tan(theta),
        }
        if ixz == 0.0:
            d["_lat_lp"], d["_lat_nr"] = qsb / ix, qsb / iz
        else:
            d["_lat_qsb"] = qsb
        return d

    def coefs(x, u, p, c):
        th = p["_theta"] if "_theta" in p else transform(p)["_theta"]
        k = u["_lat_kb"] if "_lat_kb" in u else c["b"] / (2.0 * u["vtas"])
        reg = np.empty(x.shape[:-1] + (6,))
        reg[..., 0] = 1.0
        reg[..., 1] = x[..., 0]
        reg[..., 2] = k * x[..., 1]
        reg[..., 3] = k * x[..., 2]
        reg[..., 4] = u["da"]
        reg[..., 5] = u["dr"]
        co = (reg[:, None, :] @ th)[:, 0, :] if reg.ndim == 2 else reg @ th
        return co[..., 0], co[..., 1], co[..., 2]

    def f(x, u, p, c):
        if "_lat_kb" not in u:
            u = {**u, **derived(u, c)}
        pr, r, phi = x[..., 1], x[..., 2], x[..., 3]
        cy, cl, cn = coefs(x, u, p, c)
        q = u["q"]
        q_on = not (q.__class__ is float and q == 0.0)
        bdot = (
            u["_lat_ky"] * cy + u["_lat_sa"] * pr - u["_lat_ca"] * r + u["_lat_gct"] * np.sin(phi)
        )
        ix, iy, iz, ixz = c["ix"], c["iy"], c["iz"], c["ixz"]
        if ixz == 0.0 and not q_on:
            pdot = u["_lat_lp"] * cl
            rdot = u["_lat_nr"] * cn
        else:
            qsb = u["_lat_qsb"] if "_lat_qsb" in u else u["qbar"] * c["s"] * c["b"]
            lb = qsb * cl
            nb = qsb * cn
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
            phidot = pr + u["_lat_tt"] * (q * np.sin(phi) + r * np.cos(phi))
        else:
            phidot = pr + u["_lat_tt"] * (r * np.cos(phi))
        out = np.empty(np.shape(bdot) + (4,))
        out[..., 0] = bdot
        out[..., 1] = pdot
        out[..., 2] = rdot
        out[..., 3] = phidot
        return out

    def h(x, xdot, u, p, c):
        cols = []
        for o in outputs:
            idx = {"beta": 0, "p": 1, "r": 2, "phi": 3}.get(o)
            if idx is not None:
                cols.append(x[..., idx])
            elif o == "pdot":
                cols.append(xdot[..., 1])
            elif o == "rdot":
                cols.append(xdot[..., 2])
            else:
                cy = coefs(x, u, p, c)[0]
                cols.append(u["qbar"] * c["s"] * cy / c["mass"])
        return cm.stack_last(*cols)

    params = []
    for prefix, d in _DEFAULTS.items():
        for suffix, val in d.items():
            name = prefix + suffix
            params.append(
                Parameter(name, _UNITS[suffix], val, "absent" if name in absent else "free")
            )
    names = {p.name for p in params}
    unknown = [a for a in absent if a not in names]
    if unknown:
        raise EstimationError(f"lateral: unknown parameter(s) {unknown} in absent")

    def terms(prefix: str):
        return {
            prefix + "0": cm.one,
            prefix + "b": cm.channel("beta"),
            prefix + "p": cm.rate_hat("p", "b"),
            prefix + "r": cm.rate_hat("r", "b"),
            prefix + "da": cm.channel("da"),
            prefix + "dr": cm.channel("dr"),
        }

    regs = (
        Regression("CY", cm.measured_cy, terms("CY")),
        Regression("Cl", cm.measured_cl_roll, terms("Cl")),
        Regression("Cn", cm.measured_cn, terms("Cn")),
    )
    return Model(
        name="lateral",
        states=("beta", "p", "r", "phi"),
        state_channels=("beta", "p", "r", "phi"),
        outputs=outputs,
        inputs=("da", "dr", "qbar", "vtas", "alpha", "theta"),
        parameters=tuple(params),
        state_fn=f,
        output_fn=h,
        constants=("s", "b", "mass", "ix", "iy", "iz", "ixz", "g"),
        optional_inputs={"q": 0.0},
        regressions=regs,
        output_units=tuple(_OUTPUTS[o] for o in outputs),
        description="lateral-directional (beta, p, r, phi), nondimensional derivatives",
        param_transform=transform,
        input_fn=derived,
    )
