"""Drag polars from dynamic maneuvers: direct (per-sample CL-CD) and model-based (output error).

Public API: ``PolarManeuver`` (input), ``direct_polar``, ``model_polar``, ``PolarFit``,
``FilterCriteria``, ``PolarError``. See docs/polar.md.
"""

from analysis.polar.data import PolarManeuver
from analysis.polar.direct import DirectPolarResult, PolarPoints, direct_polar, polar_points
from analysis.polar.errors import PolarError
from analysis.polar.filtering import REASONS, FilterCriteria
from analysis.polar.model_based import ModelPolarResult, model_polar
from analysis.polar.result import ModelFitDetail, PolarFit, derived_figures

__all__ = [
    "REASONS",
    "DirectPolarResult",
    "FilterCriteria",
    "PolarManeuver",
    "ModelFitDetail",
    "ModelPolarResult",
    "PolarError",
    "PolarFit",
    "PolarPoints",
    "derived_figures",
    "direct_polar",
    "model_polar",
    "polar_points",
]
