"""Which built-in model fits which maneuver (type and axis): the first request check of the
derivatives job, light enough to run before the estimators are imported (the CLI's
``--check`` refuses a mismatch with it)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

# the axes a maneuver type excites; a model fits a maneuver that excites one of its axes
TYPE_AXES = {
    "short_period": ("pitch",), "phugoid": ("pitch",), "roller_coaster": ("pitch",),
    "windup_turn": ("pitch",), "thrust_input": ("pitch", "thrust"), "flap_input": ("pitch",),
    "aileron_roll": ("roll",), "bank_to_bank": ("roll",), "rudder_input": ("yaw",),
    "dutch_roll": ("yaw", "roll"), "steady_heading_sideslip": ("yaw", "roll"),
}  # fmt: skip
MODEL_AXES = {"short_period": ("pitch",), "longitudinal": ("pitch", "thrust"),
              "lateral": ("roll", "yaw")}  # fmt: skip
MODEL_FOR_AXIS = {"pitch": "short_period", "thrust": "longitudinal", "roll": "lateral",
                  "yaw": "lateral"}  # fmt: skip


def type_mismatch(model: str, infos: Sequence[tuple[int, Mapping[str, Any]]]) -> str | None:
    """Why built-in ``model`` does not fit one of the maneuvers (``infos``: id and a mapping
    with its ``type`` and ``axis``), or None; a model that is not built in always fits."""
    axes = MODEL_AXES.get(model)
    if axes is None:
        return None
    for mid, info in infos:
        typ, axis = info.get("type") or "", info.get("axis") or "none"
        have = TYPE_AXES.get(typ) or ((axis,) if axis in MODEL_FOR_AXIS else ())
        if have and not set(have) & set(axes):
            return (
                f"model {model} does not fit maneuver {mid} ({typ}, {'/'.join(have)} axis): "
                f"use --model {MODEL_FOR_AXIS[have[0]]}, or --force to run it anyway"
            )
    return None


def maneuver_labels(catalog: Any, ids: Sequence[int]) -> list[tuple[int, dict[str, str]]]:
    """(id, {type, axis}) of catalog maneuvers."""
    from sqlalchemy import select

    from ftdb.models import Maneuver

    with catalog.session() as s:
        rows = s.execute(select(Maneuver.id, Maneuver.type, Maneuver.axis).where(
            Maneuver.id.in_(list(ids)))).tuples().all()  # fmt: skip
    return [(i, {"type": t, "axis": a}) for i, t, a in rows]
