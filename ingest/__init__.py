"""Ingest: file readers, channel profiles, quality checks and the ingest pipeline.

The public names are imported from their modules when first used. See docs/api.md.
"""

from ftdb.exports import lazy_exports as _lazy_exports

_EXPORTS = {
    "IngestError": "ingest.pipeline",
    "IngestOptions": "ingest.pipeline",
    "IngestResult": "ingest.pipeline",
    "ingest_path": "ingest.pipeline",
    "ingest_paths": "ingest.pipeline",
    "detect": "ingest.readers.registry",
    "read": "ingest.readers.registry",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = _lazy_exports(__name__, _EXPORTS)
