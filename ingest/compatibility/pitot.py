"""Impact-pressure (pitot-static) calibration data: what the check needs to fit qc.

When a maneuver has ``qc`` and ``ps``, the compatibility check fits the impact pressure as an
output, ``qc = qc_scale qc(V, ps, T) + qc_bias`` with V the reconstructed probe airspeed
(``kinematics.impact``, compressible). The static temperature is the measured ``sat``, else
from ``tt`` and the measured Mach, else the ISA temperature at the pressure altitude;
smoothed over ``TEMPERATURE_SMOOTHING_S`` (its noise would otherwise enter the modelled qc).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.ndimage import uniform_filter1d

from ftdb import atmosphere

from .errors import CompatibilityError

__all__ = ["QC_PARAMETERS", "TEMPERATURE_SMOOTHING_S", "air_for_qc", "held_with_airspeed"]

MIN_SAMPLES = 20


def _samples(name: str, values: object, n: int) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.ndim != 1 or len(a) != n:
        raise CompatibilityError(
            f"expected a 1-D array of {n} samples, got shape {a.shape}", channel=name
        )
    return a


QC_PARAMETERS: tuple[str, ...] = ("qc_bias", "qc_scale")
TEMPERATURE_SMOOTHING_S = 1.0  # running mean of the static temperature for the qc model


def _fill(t: np.ndarray, min_samples: int, x: np.ndarray) -> np.ndarray | None:
    """x with missing samples interpolated linearly (held at the ends); None when fewer than
    ``min_samples`` are finite."""
    ok = np.isfinite(x)
    if int(ok.sum()) < min_samples:
        return None
    return x if ok.all() else np.interp(t, t[ok], x[ok])


def air_for_qc(
    t: np.ndarray,
    channels: Mapping[str, np.ndarray],
    kept: slice,
    enabled: bool = True,
    min_samples: int = MIN_SAMPLES,
) -> tuple[dict[str, np.ndarray] | None, str | None]:
    """What the impact-pressure calibration needs over the kept samples: ``qc`` (as measured,
    NaN where none), ``ps`` [Pa] and static temperature ``sat`` [K] (measured sat, else from
    tt and the measured Mach, else ISA at the pressure altitude), or None with a note."""
    if not enabled or "qc" not in channels or "ps" not in channels:
        return None, None
    n = len(np.asarray(channels["qc"]))
    qc = _samples("qc", channels["qc"], n)[kept]
    qc = np.where(np.isfinite(qc), qc, np.nan)
    ps = _fill(t, min_samples, _samples("ps", channels["ps"], n)[kept])
    if ps is None or int(np.sum(np.isfinite(qc))) < min_samples or np.nanmedian(qc) <= 0:
        return None, "qc not calibrated: too few samples of qc and ps"
    if "sat" in channels:
        sat = _fill(t, min_samples, _samples("sat", channels["sat"], n)[kept])
    elif "tt" in channels:
        tt = _fill(t, min_samples, _samples("tt", channels["tt"], n)[kept])
        mach = atmosphere.mach_from_pressures(np.interp(t, t[np.isfinite(qc)],
                                                        qc[np.isfinite(qc)]), ps)  # fmt: skip
        sat = None if tt is None else atmosphere.static_temperature(tt, mach)
    else:
        sat = atmosphere.temperature(atmosphere.pressure_altitude(ps))
    if sat is None or not np.all(np.isfinite(sat)) or np.any(sat <= 0):
        return None, "qc not calibrated: no usable temperature (sat or tt)"
    # The temperature varies slowly; its noise would enter the modelled qc (0.1 K is 0.04 %).
    size = int(np.clip(round(TEMPERATURE_SMOOTHING_S / np.median(np.diff(t))), 1, len(t)))
    sat = uniform_filter1d(sat, size, mode="nearest")
    return {"qc": qc, "ps": ps, "sat": sat}, None


def held_with_airspeed(
    free: tuple[str, ...], default: tuple[str, ...], outputs: Mapping[str, np.ndarray]
) -> dict[str, str]:
    """qc parameters still ``free`` whose airspeed counterpart (``vtas_scale`` for
    ``qc_scale``, ``vtas_bias`` for ``qc_bias``) the identifiability rule held although the
    ``default`` set had it: qc is calibrated against the reconstructed airspeed, which then
    rests on the held value (demo jet: qc_scale 0.98 against 1.005), name -> reason."""
    out: dict[str, str] = {}
    if "vtas" not in outputs:
        return out
    for kind in ("scale", "bias"):
        q, v = f"qc_{kind}", f"vtas_{kind}"
        if q in free and v in default and v not in free:
            out[q] = (
                f"not identifiable from this maneuver (qc is calibrated against the airspeed, "
                f"whose {v} is held)"
            )
    return out
