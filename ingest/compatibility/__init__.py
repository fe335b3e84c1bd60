"""Data compatibility: flight-path reconstruction (docs/compatibility.md).

Pure: arrays in, frozen dataclasses out. ``reconstruct`` checks one maneuver by output error,
``reconstruct_filter_error`` by the filter-error method (turbulent air), ``reconstruct_record``
a whole record, ``fit_joint`` several maneuvers together (shared sensor errors, sharing rules
in ``Sharing``), ``apply_corrections`` removes the estimated sensor errors from measured
channels; ``choose_method`` picks output or filter error for a maneuver. The catalog side
(``step.py``: the post-ingest step and ``run_on_record``, which checks a record already in
the catalog; ``joint_step.py``: ``run_joint``) is loaded on first use.
"""

from typing import Any

from .config import CompatibilityConfig, CompatibilityLimits, SensorGeometry
from .corrections import apply_corrections
from .errors import CompatibilityError
from .filter_error import reconstruct_filter_error
from .joint import JointManeuver, JointResult, fit_joint
from .method import choose_method, reconstruct_maneuver
from .parameters import PARAMETERS, ParameterSpec
from .reconstruct import reconstruct, reconstruct_record
from .result import ChannelFit, CompatibilityResult, LimitCheck, ParameterEstimate
from .sharing import ManeuverKey, Sharing, parse_sharing

__all__ = [
    "PARAMETERS",
    "ChannelFit",
    "CompatibilityConfig",
    "CompatibilityError",
    "CompatibilityLimits",
    "CompatibilityResult",
    "JointManeuver",
    "JointResult",
    "LimitCheck",
    "ManeuverKey",
    "ParameterEstimate",
    "ParameterSpec",
    "SensorGeometry",
    "Sharing",
    "apply_corrections",
    "choose_method",
    "fit_joint",
    "parse_sharing",
    "reconstruct",
    "reconstruct_filter_error",
    "reconstruct_maneuver",
    "reconstruct_record",
    "run_joint",
    "run_on_record",
]


def __getattr__(name: str) -> Any:
    if name == "run_on_record":
        from .step import run_on_record

        return run_on_record
    if name == "run_joint":
        from .joint_step import run_joint

        return run_joint
    raise AttributeError(name)
