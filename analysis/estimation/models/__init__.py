"""Model structures: the model-file format, built-in models (shipped model files), a generic
linear model and the registry."""

from analysis.estimation.models.base import (
    Model,
    Parameter,
    Regression,
    SignalView,
    available_models,
    get_model,
    register_model,
)
from analysis.estimation.models.linear import linear_model
from analysis.estimation.models.model_file import (
    ModelFile,
    build_model,
    builtin_file,
    is_model_file,
    lateral,
    load_if_model_file,
    load_model_file,
    longitudinal,
    short_period,
)
from analysis.estimation.models.spec import ModelSpec

for _name, _factory in (
    ("short_period", short_period),
    ("longitudinal", longitudinal),
    ("lateral", lateral),
):
    if _name not in available_models():
        register_model(_name, factory=_factory)

__all__ = [
    "Model",
    "ModelFile",
    "ModelSpec",
    "Parameter",
    "Regression",
    "SignalView",
    "available_models",
    "build_model",
    "builtin_file",
    "get_model",
    "is_model_file",
    "lateral",
    "linear_model",
    "load_if_model_file",
    "load_model_file",
    "longitudinal",
    "register_model",
    "short_period",
]
