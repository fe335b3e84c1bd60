"""Stability and control derivative estimation: models (model files, docs/models.md), equation
error, stepwise regression, output error, filter error, stabilised output error, fit quality
(pure: arrays in, frozen dataclasses out). See docs/estimation.md."""

from analysis.estimation.data import AircraftConstants, Maneuver
from analysis.estimation.equation_error import EquationErrorResult, equation_error
from analysis.estimation.errors import EstimationError
from analysis.estimation.fit_quality import FitQuality, fit_quality
from analysis.estimation.models import (
    Model,
    ModelFile,
    Parameter,
    Regression,
    available_models,
    get_model,
    lateral,
    linear_model,
    load_model_file,
    longitudinal,
    register_model,
    short_period,
)
from analysis.estimation.output_error import OutputErrorResult, output_error
from analysis.estimation.regression import RegressionResult, least_squares
from analysis.estimation.simulation import simulate

__all__ = [
    "AircraftConstants",
    "EquationErrorResult",
    "EstimationError",
    "FitQuality",
    "Maneuver",
    "Model",
    "ModelFile",
    "OutputErrorResult",
    "Parameter",
    "Regression",
    "RegressionResult",
    "available_models",
    "equation_error",
    "fit_quality",
    "get_model",
    "lateral",
    "least_squares",
    "linear_model",
    "load_model_file",
    "longitudinal",
    "output_error",
    "register_model",
    "short_period",
    "simulate",
]
