"""Analysis runs with provenance, their estimates, drag polars, input designs and reviews."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import Float, ForeignKey, Index, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column, relationship

from ftdb.models.base import Base, JsonDict, utcnow


class AnalysisRun(Base):
    """One analysis: kind (derivatives, polar, compatibility, ...), method, model, settings,
    code version, status (ftdb.vocab.RUN_STATUSES: running, done, warn, failed, abandoned),
    timings [s] and error. A running run's job refreshes ``heartbeat_at`` and names its
    process (``pid`` on ``host``); a run whose process is gone is marked abandoned."""

    __tablename__ = "analysis_runs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(30))
    method: Mapped[str] = mapped_column(String(30), default="")
    model: Mapped[str] = mapped_column(String(100), default="")
    aircraft_id: Mapped[int | None] = mapped_column(ForeignKey("aircraft.id"))
    parameters: Mapped[JsonDict] = mapped_column(default=dict)
    code_version: Mapped[str] = mapped_column(String(100), default="")
    status: Mapped[str] = mapped_column(String(10), default="running")
    error: Mapped[str | None] = mapped_column(Text)
    result: Mapped[JsonDict] = mapped_column(default=dict)
    store_path: Mapped[str | None] = mapped_column(String(300))
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    finished_at: Mapped[datetime | None]
    duration_s: Mapped[float | None] = mapped_column(Float)
    created_by: Mapped[str] = mapped_column(String(100), default="")
    heartbeat_at: Mapped[datetime | None]
    pid: Mapped[int | None] = mapped_column(Integer)
    host: Mapped[str | None] = mapped_column(String(255))

    inputs: Mapped[list[RunInput]] = relationship(
        back_populates="run", cascade="all, delete-orphan", order_by="RunInput.id"
    )
    estimates: Mapped[list[Estimate]] = relationship(
        back_populates="run", cascade="all, delete-orphan", order_by="Estimate.id"
    )
    __table_args__ = (Index("ix_analysis_runs_kind_status", "kind", "status"),)


class RunInput(Base):
    """A maneuver used by a run, with the hash of the data it read. ``removed`` says when the
    maneuver (or its record) was deleted afterwards: which one, by whom and when; the ids are
    then NULL and the data hash stays."""

    __tablename__ = "run_inputs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("analysis_runs.id", ondelete="CASCADE"))
    maneuver_id: Mapped[int | None] = mapped_column(ForeignKey("maneuvers.id"))
    record_id: Mapped[int | None] = mapped_column(ForeignKey("records.id"))
    data_hash: Mapped[str] = mapped_column(String(64), default="")
    removed: Mapped[str | None] = mapped_column(Text)

    run: Mapped[AnalysisRun] = relationship(back_populates="inputs")
    __table_args__ = (
        UniqueConstraint("run_id", "maneuver_id"),
        Index("ix_run_inputs_maneuver", "maneuver_id"),
    )


class Estimate(Base):
    """An estimated parameter: value, standard error (Cramér–Rao bound or LS), unit."""

    __tablename__ = "estimates"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("analysis_runs.id", ondelete="CASCADE"))
    parameter: Mapped[str] = mapped_column(String(50))
    value: Mapped[float] = mapped_column(Float)
    std_error: Mapped[float | None] = mapped_column(Float)
    unit: Mapped[str] = mapped_column(String(30), default="1/rad")
    maneuver_id: Mapped[int | None] = mapped_column(ForeignKey("maneuvers.id"))
    extra: Mapped[JsonDict] = mapped_column(default=dict)

    run: Mapped[AnalysisRun] = relationship(back_populates="estimates")
    __table_args__ = (Index("ix_estimates_parameter", "parameter", "run_id"),)


class DragPolar(Base):
    """A fitted drag polar of one Mach band: CD = CD0 + k CL^2 (and the offset form)."""

    __tablename__ = "drag_polars"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("analysis_runs.id", ondelete="CASCADE"))
    mach_low: Mapped[float] = mapped_column(Float)
    mach_high: Mapped[float] = mapped_column(Float)
    mach_mean: Mapped[float | None] = mapped_column(Float)
    cd0: Mapped[float] = mapped_column(Float)
    cd0_se: Mapped[float | None] = mapped_column(Float)
    k: Mapped[float] = mapped_column(Float)
    k_se: Mapped[float | None] = mapped_column(Float)
    cdmin: Mapped[float | None] = mapped_column(Float)
    cl_dmin: Mapped[float | None] = mapped_column(Float)
    oswald_e: Mapped[float | None] = mapped_column(Float)
    ld_max: Mapped[float | None] = mapped_column(Float)
    cl_ld_max: Mapped[float | None] = mapped_column(Float)
    n_points: Mapped[int] = mapped_column(Integer, default=0)
    details: Mapped[JsonDict] = mapped_column(default=dict)
    points_path: Mapped[str | None] = mapped_column(String(300), doc="store key of CL-CD points")


class InputDesign(Base):
    """A designed input signal: kind, design parameters, metrics (band, peak factor)."""

    __tablename__ = "input_designs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100))
    kind: Mapped[str] = mapped_column(String(20))
    aircraft_id: Mapped[int | None] = mapped_column(ForeignKey("aircraft.id"))
    parameters: Mapped[JsonDict] = mapped_column(default=dict)
    metrics: Mapped[JsonDict] = mapped_column(default=dict)
    signal: Mapped[JsonDict] = mapped_column(default=dict, doc="t [s] and commands [rad]")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    created_by: Mapped[str] = mapped_column(String(100), default="")


class Review(Base):
    """An engineer's verdict (accepted, rejected, repeat) on a run or one of its estimates."""

    __tablename__ = "reviews"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("analysis_runs.id", ondelete="CASCADE"))
    estimate_id: Mapped[int | None] = mapped_column(ForeignKey("estimates.id", ondelete="CASCADE"))
    verdict: Mapped[str] = mapped_column(String(10))
    reviewer_id: Mapped[int] = mapped_column(ForeignKey("users.id"))
    comment: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    __table_args__ = (Index("ix_reviews_run", "run_id", "created_at"),)
