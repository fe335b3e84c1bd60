"""ftdb core: catalog schema, time-history store, settings, atmosphere and the demo simulation.

Importing ``ftdb`` loads no format library, no analysis code and no UI; the public names
below are imported from their modules when first used. See docs/api.md.
"""

__version__ = "0.1.0"

from ftdb.exports import lazy_exports as _lazy_exports  # noqa: E402

_EXPORTS = {
    "Catalog": "ftdb.catalog",
    "CatalogError": "ftdb.catalog",
    "RequestError": "ftdb.catalog",
    "load_settings": "ftdb.settings",
    "ManeuverFilter": "ftdb.query",
    "query_maneuvers": "ftdb.query",
    "explain": "ftdb.query",
    "maneuver_data": "ftdb.runs",
    "RunRecorder": "ftdb.runs",
    "run_summary": "ftdb.runs",
    "list_runs": "ftdb.runs",
    "estimates_frame": "ftdb.estimates",
    "runs_frame": "ftdb.estimates",
}
__all__ = ["__version__", *_EXPORTS]
__getattr__, __dir__ = _lazy_exports(__name__, _EXPORTS)
