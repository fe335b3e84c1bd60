"""Pure flight-test analyses: estimators, modal characteristics, drag polars, input design.

The catalog jobs (``run_derivatives``, ``run_polar``, ``run_batch``) and the pure entry points
are imported from their modules when first used. See docs/api.md.
"""

from ftdb.exports import lazy_exports as _lazy_exports

_EXPORTS = {
    "run_derivatives": "analysis.jobs.derivatives",
    "run_polar": "analysis.jobs.polar",
    "run_batch": "analysis.jobs.batch",
    "output_error": "analysis.estimation",
    "equation_error": "analysis.estimation",
    "get_model": "analysis.estimation",
    "direct_polar": "analysis.polar",
    "model_polar": "analysis.polar",
    "FilterCriteria": "analysis.polar",
    "PolarManeuver": "analysis.polar",
    "design_3211": "analysis.design",
    "design_multisine": "analysis.design",
    "model_from_aircraft": "analysis.design",
    "assess": "analysis.design",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = _lazy_exports(__name__, _EXPORTS)
