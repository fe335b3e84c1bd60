"""Ingest options, results and errors (``ingest.pipeline`` re-exports them)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ingest.quality import CheckResult
from ingest.record import ReaderError

CHUNK_ROWS = 65_536
ProgressCallback = Callable[[str, float, str], None]
"""``progress(path, fraction_done, message)``."""


class IngestError(ReaderError):
    """A file that cannot be ingested; ``str()`` is one line naming the file (and channel)."""


@dataclass(frozen=True)
class IngestOptions:
    """Options from ``config`` (``--config KEY=VALUE``).

    ``checks`` (on): quality checks; ``derive`` (on): derived channels; ``compat`` (off):
    compatibility per maneuver; ``chunk_rows``: rows per streamed chunk; ``configuration``:
    aircraft configuration name (overrides the sidecar); ``<step>=off`` for any post-ingest
    step name (e.g. ``segment=off``) skips that step.
    """

    checks: bool = True
    derive: bool = True
    compat: bool = False
    chunk_rows: int = CHUNK_ROWS
    configuration: str | None = None
    disabled_steps: frozenset[str] = frozenset()

    @classmethod
    def from_config(cls, config: Mapping[str, Any] | None) -> IngestOptions:
        """Parse a KEY=VALUE mapping; unknown keys and bad values raise ValueError."""
        if not config:
            return cls()
        from ingest import post_steps

        steps = {n for n, _ in post_steps.POST_INGEST_STEPS} - {"compatibility"}
        known = {"checks", "derive", "compat", "chunk_rows", "configuration"} | steps
        bad = sorted(set(config) - known)
        if bad:
            raise ValueError(f"unknown --config key(s) {bad}; known: {sorted(known)}")

        def flag(key: str, default: bool) -> bool:
            v = config.get(key, default)
            if isinstance(v, bool):
                return v
            s = str(v).strip().lower()
            if s in {"on", "true", "yes", "1"}:
                return True
            if s in {"off", "false", "no", "0"}:
                return False
            raise ValueError(f"--config {key}={v!r}: expected on or off")

        try:
            rows = int(config.get("chunk_rows", CHUNK_ROWS))
        except (TypeError, ValueError):
            raise ValueError(
                f"--config chunk_rows={config['chunk_rows']!r}: not an integer"
            ) from None
        if rows < 16:
            raise ValueError("--config chunk_rows must be >= 16")
        cfg = config.get("configuration")
        return cls(
            checks=flag("checks", True),
            derive=flag("derive", True),
            compat=flag("compat", False),
            chunk_rows=rows,
            configuration=None if cfg in (None, "") else str(cfg),
            disabled_steps=frozenset(n for n in steps if n in config and not flag(n, True)),
        )

    def runs_step(self, name: str) -> bool:
        """Whether post-ingest step ``name`` runs: not switched off, and ``compatibility``
        only with ``compat`` on (so that its libraries are not even imported otherwise)."""
        if name == "compatibility" and not self.compat:
            return False
        return name not in self.disabled_steps


@dataclass(frozen=True)
class IngestResult:
    """What happened to one file. ``status``: ingested, skipped (already there) or failed."""

    path: str
    status: str
    record_id: int | None = None
    version: int | None = None
    sha256: str | None = None
    format: str | None = None
    channels: int = 0
    derived: int = 0
    duration_s: float = 0.0
    checks: Mapping[str, int] = field(default_factory=dict)
    verdict: str | None = None
    error: str | None = None
    elapsed_s: float = 0.0
    notes: tuple[str, ...] = ()
    check_results: tuple[CheckResult, ...] = field(default=(), repr=False)

    def as_dict(self, *, with_checks: bool = False) -> dict[str, Any]:
        """JSON-serialisable summary (``with_checks``: every check result too)."""
        out = {
            "path": self.path,
            "status": self.status,
            "record_id": self.record_id,
            "version": self.version,
            "sha256": self.sha256,
            "format": self.format,
            "channels": self.channels,
            "derived": self.derived,
            "duration_s": self.duration_s,
            "checks": dict(self.checks),
            "verdict": self.verdict,
            "error": self.error,
            "elapsed_s": self.elapsed_s,
            "notes": list(self.notes),
        }
        if with_checks:
            out["check_results"] = [c.as_dict() for c in self.check_results]
        return out
