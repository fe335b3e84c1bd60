"""The catalog side of the compatibility check: the post-ingest step.

Per maneuver of the new record (``--config compat=on``): read the channels over the maneuver,
reconstruct the flight path (:func:`ingest.compatibility.reconstruct`) with the sensor
geometry, free parameters and limits of the channel profile, and store a ``compatibility``
check result with the summary figures.
"""

from __future__ import annotations

from typing import Any

from ingest.quality import CheckResult

__all__ = ["COMPAT_CHANNELS", "post_ingest_step"]

COMPAT_CHANNELS = (
    "ax",
    "ay",
    "az",
    "p",
    "q",
    "r",
    "vtas",
    "phi",
    "theta",
    "psi",
    "alpha_vane",
    "beta_vane",
    "alpha",
    "beta",
    "h",
    "vn",
    "ve",
    "vd",
)


def _pos(profile: Any, sensor: str) -> tuple[float, float, float] | None:
    return profile.position(sensor) if profile is not None else None


def post_ingest_step(ctx: Any) -> None:
    """Data compatibility (flight-path reconstruction) per maneuver, when ``compat`` is on.

    ``ctx`` is the pipeline's ``IngestContext`` (inside the record's transaction).
    """
    if not ctx.options.compat:
        return
    if not ctx.maneuvers:
        ctx.notes.append("compatibility: no maneuvers to check")
        return
    from ingest import compatibility as compat

    prof = ctx.profile
    comp = dict(prof.compatibility) if prof else {}
    sensors = ("alpha_vane", "beta_vane", "accelerometer", "pitot", "gps_antenna")
    geometry = compat.SensorGeometry(**{k: v for k in sensors if (v := _pos(prof, k))})
    limits_kw = comp.get("limits", {})
    try:
        limits = (
            compat.CompatibilityLimits(**limits_kw) if limits_kw else compat.CompatibilityLimits()
        )
    except TypeError as exc:
        ctx.notes.append(f"compatibility: bad [compatibility.limits] in profile: {exc}")
        limits = compat.CompatibilityLimits()
    cfg_kw = {k: v for k, v in comp.items() if k != "limits"}
    try:
        config = compat.CompatibilityConfig(geometry=geometry, limits=limits, **cfg_kw)
    except TypeError as exc:
        ctx.notes.append(f"compatibility: bad [compatibility] in profile: {exc}")
        config = compat.CompatibilityConfig(geometry=geometry, limits=limits)
    for m in ctx.maneuvers:
        t, chans = ctx.read_window(COMPAT_CHANNELS, m.t_start, m.t_end)
        try:
            res = compat.reconstruct(t, chans, config=config)
        except Exception as exc:  # noqa: BLE001 - one maneuver must not sink the record
            problem = getattr(exc, "problem", None) or str(exc)
            ctx.add_check(
                CheckResult(
                    "compatibility",
                    "fail",
                    {"error": str(problem)[:500]},
                    f"compatibility could not run: {str(exc)[:300]}",
                ),
                maneuver_id=m.id,
            )
            continue
        ctx.add_check(
            CheckResult(
                "compatibility",
                res.verdict,
                res.summary(),
                f"compatibility {res.verdict} on maneuver {m.id}",
            ),
            maneuver_id=m.id,
        )
