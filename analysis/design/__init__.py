"""Input-signal design for test points: multisteps, sweeps, orthogonal multisines.

Pure functions (arrays and keywords in, frozen dataclasses out). See docs/design.md.
"""

from .designs import (
    DOUBLET_OMEGA_DT,
    OMEGA_DT,
    SURFACE_FOR_AXIS,
    Design,
    allowed_axes,
    default_band,
    design_3211,
    design_doublet,
    design_multisine,
    design_multistep,
    design_pulse,
    design_step,
    design_sweep,
    shape_peak_omega_dt,
)
from .export import design_figure, read_design_csv, to_csv
from .models import (
    AircraftModel,
    Airframe,
    FlightCondition,
    LinearModel,
    SpeedTerms,
    model_from_aircraft,
)
from .predict import (
    DEFAULT_NOISE,
    DEFAULT_PARAMETERS,
    Assessment,
    CramerRaoBounds,
    PredictedResponse,
    assess,
    compare,
    cramer_rao_bounds,
    predict_response,
)
from .spectrum import (
    EnergySpectrum,
    cross_correlation,
    energy_spectrum,
    half_power_band,
    relative_peak_factor,
)

__all__ = [
    "DEFAULT_NOISE",
    "DEFAULT_PARAMETERS",
    "SpeedTerms",
    "AircraftModel",
    "Airframe",
    "Assessment",
    "CramerRaoBounds",
    "FlightCondition",
    "LinearModel",
    "PredictedResponse",
    "assess",
    "compare",
    "cramer_rao_bounds",
    "design_figure",
    "model_from_aircraft",
    "predict_response",
    "read_design_csv",
    "to_csv",
    "DOUBLET_OMEGA_DT",
    "OMEGA_DT",
    "SURFACE_FOR_AXIS",
    "allowed_axes",
    "Design",
    "EnergySpectrum",
    "cross_correlation",
    "default_band",
    "design_3211",
    "design_doublet",
    "design_multisine",
    "design_multistep",
    "design_pulse",
    "design_step",
    "design_sweep",
    "energy_spectrum",
    "half_power_band",
    "relative_peak_factor",
    "shape_peak_omega_dt",
]
