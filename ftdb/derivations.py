"""Which canonical channels ingest derives from which others: the one table of routes.

``ingest.derived`` plans and computes derived channels from :data:`ROUTES`; analyses name the
channels they need and, when some are missing, say how to get them with
:func:`derivation_hint` / :func:`missing_channels_hint` built from the same table.

Routes, tried in order (a later route adds only what the earlier ones did not give):

* ``pressures``: static pressure ``ps`` and impact pressure ``qc`` (or total pressure ``pt``),
  with the static ``sat`` or total ``tt`` temperature where mapped;
* ``airspeed``: one airspeed (``vcas``, ``mach``, ``veas`` or ``vtas``, first mapped wins) with
  the pressure altitude ``h`` (or ``ps``), and ``sat``/``tt`` where mapped;
* ``ground_velocity``: GNSS/INS velocity ``vn``, ``ve``, ``vd`` minus the wind (``wind_n``,
  ``wind_e``, optional ``wind_d``; zero when the sidecar declares ``calm_air``) with ``h``;
* ``flow_angles``: vane angles moved to the CG with ``p``, ``q``, ``r`` and ``vtas``.

Without a measured temperature the air data use the ISA temperature at the pressure altitude;
the plan says so (``assumptions``). Attitudes (``theta``, ``phi``, ``psi``) are never derived.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

__all__ = [
    "AIR_DATA",
    "ROUTES",
    "PlannedDerivation",
    "Route",
    "derivation_hint",
    "missing_channels_hint",
    "plan_derivations",
]

AIR_DATA = ("ps", "h", "qc", "mach", "vcas", "vtas", "veas", "qbar", "rho", "sat")
CALM_AIR = "calm air (sidecar calm_air)"
ISA_TEMPERATURE = "ISA temperature at h"


@dataclass(frozen=True)
class Route:
    """One way of deriving channels: every group of ``needs`` must have one mapped channel
    (the first mapped of the group is used), ``optional`` channels are used where mapped."""

    name: str
    needs: tuple[tuple[str, ...], ...]
    optional: tuple[str, ...]
    outputs: tuple[str, ...]
    hint: str


ROUTES: tuple[Route, ...] = (
    Route("pressures", (("ps",), ("qc", "pt")), ("sat", "tt"), AIR_DATA, "ps and qc (or pt)"),
    Route(
        "airspeed",
        (("vcas", "mach", "veas", "vtas"), ("h", "ps")),
        ("sat", "tt"),
        AIR_DATA,
        "vtas (or vcas, veas, mach) with h (pressure altitude)",
    ),
    Route(
        "ground_velocity",
        (("vn",), ("ve",), ("vd",), ("h", "ps"), ("wind_n",), ("wind_e",)),
        ("wind_d", "sat", "tt"),
        AIR_DATA,
        "vn, ve, vd with h and the wind wind_n, wind_e (or calm_air in the sidecar)",
    ),
    Route(
        "flow_angles",
        (("alpha_vane", "beta_vane"), ("p",), ("q",), ("r",), ("vtas",)),
        ("alpha_vane", "beta_vane"),
        ("alpha", "beta"),
        "alpha_vane (beta_vane for beta) with p, q, r and an airspeed",
    ),
)

# an output is produced only when its own input is there
_OUTPUT_NEEDS = {"alpha": "alpha_vane", "beta": "beta_vane", "sat": "tt"}
_WIND = ("wind_n", "wind_e")

# channels no route derives: what the source channel is, for the hint
_SOURCE = {
    "theta": "pitch attitude (INS/AHRS)",
    "phi": "bank angle (INS/AHRS)",
    "psi": "heading (INS/AHRS)",
    "p": "roll rate (gyro)",
    "q": "pitch rate (gyro)",
    "r": "yaw rate (gyro)",
    "ax": "longitudinal acceleration",
    "ay": "lateral acceleration",
    "az": "normal acceleration",
    "de": "elevator position",
    "da": "aileron position",
    "dr": "rudder position",
    "throttle": "throttle lever position",
}


@dataclass(frozen=True)
class PlannedDerivation:
    """One route to run: the channels it reads, the ones it writes, what it assumes."""

    route: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    assumptions: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """``"vtas, h; ISA temperature at h"``: inputs, then assumptions (for the channels)."""
        text = ", ".join(self.inputs)
        return f"{text}; {'; '.join(self.assumptions)}" if self.assumptions else text


def plan_derivations(
    available: Iterable[str], *, calm_air: bool = False
) -> list[PlannedDerivation]:
    """The routes to run, in order, for the mapped channels ``available``.

    Each route is used once, when all its needs are met (by mapped or earlier-derived
    channels) and it yields a channel not there yet; ``calm_air`` stands in for the wind.
    """
    have = set(available)
    out: list[PlannedDerivation] = []
    for route in ROUTES:
        inputs: list[str] = []
        assumptions: list[str] = []
        ok = True
        for group in route.needs:
            found = next((c for c in group if c in have), None)
            if found is None and calm_air and group[0] in _WIND:
                if CALM_AIR not in assumptions:
                    assumptions.append(CALM_AIR)
                continue
            if found is None:
                ok = False
                break
            if found not in inputs:
                inputs.append(found)
        if not ok:
            continue
        inputs += [c for c in route.optional if c in have and c not in inputs]
        if route.outputs == AIR_DATA:
            if "sat" in inputs and "tt" in inputs:
                inputs.remove("tt")  # the measured static temperature wins
            if not {"sat", "tt"} & set(inputs):
                assumptions.append(ISA_TEMPERATURE)
        outputs = tuple(
            o
            for o in route.outputs
            if o not in have and (o not in _OUTPUT_NEEDS or _OUTPUT_NEEDS[o] in inputs)
        )
        if outputs:
            out.append(PlannedDerivation(route.name, tuple(inputs), outputs, tuple(assumptions)))
            have.update(outputs)
    return out


def derivation_hint(channel: str) -> str:
    """How to get ``channel`` from a file, e.g. ``"qbar: in the profile map qbar itself, or ps
    and qc (or pt), or vtas (or vcas, veas, mach) with h (pressure altitude), or ..."``."""
    hints = [r.hint for r in ROUTES if channel in r.outputs]
    if hints:
        return f"{channel}: in the profile map {channel} itself, or {', or '.join(hints)}"
    what = _SOURCE.get(channel)
    if what:
        return f"{channel}: not derived at ingest; map the {what} channel to {channel}"
    return f"{channel}: not derived at ingest; map a source channel to {channel} in the profile"


def missing_channels_hint(missing: Iterable[str]) -> str:
    """One line for channels an analysis lacks: ``"lacks channel(s) qbar, theta (qbar: ...;
    theta: ...)"``."""
    names = list(dict.fromkeys(missing))
    if not names:
        return ""
    hints = "; ".join(derivation_hint(c) for c in names)
    return f"lacks channel(s) {', '.join(names)} ({hints})"
