"""Aerodynamic databases built from accepted flight estimates, versioned, with the runs used."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import ForeignKey, Integer, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column, relationship

from ftdb.models.base import Base, JsonDict, utcnow


class AeroDatabase(Base):
    """One version of an aircraft configuration's aerodynamic database.

    ``axes`` the table axes (name -> breakpoints, SI: alpha rad); ``tables`` per coefficient
    the fused values and standard errors on the grid, the prior (prediction) and the
    flight-only fit; ``points`` the flight estimates used (run, estimate, value, bound,
    condition, normalised residual, outlier flag); ``settings`` the update rule and its
    constants; ``validation`` the proof of match (TIC per output, updated beside predicted);
    ``status`` done or warn with ``warnings``.
    """

    __tablename__ = "aero_databases"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    aircraft_id: Mapped[int] = mapped_column(ForeignKey("aircraft.id", ondelete="CASCADE"))
    configuration: Mapped[str] = mapped_column(String(100))
    version: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(10), default="done")
    warnings: Mapped[JsonDict] = mapped_column(default=dict)
    axes: Mapped[JsonDict] = mapped_column(default=dict)
    tables: Mapped[JsonDict] = mapped_column(default=dict)
    points: Mapped[JsonDict] = mapped_column(default=dict)
    settings: Mapped[JsonDict] = mapped_column(default=dict)
    validation: Mapped[JsonDict] = mapped_column(default=dict)
    code_version: Mapped[str] = mapped_column(String(100), default="")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    created_by: Mapped[str] = mapped_column(String(100), default="")

    runs: Mapped[list[AeroDatabaseRun]] = relationship(
        back_populates="database", cascade="all, delete-orphan", order_by="AeroDatabaseRun.id"
    )
    __table_args__ = (UniqueConstraint("aircraft_id", "configuration", "version"),)


class AeroDatabaseRun(Base):
    """An analysis run whose accepted estimates went into a database version."""

    __tablename__ = "aero_database_runs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    database_id: Mapped[int] = mapped_column(ForeignKey("aero_databases.id", ondelete="CASCADE"))
    run_id: Mapped[int | None] = mapped_column(ForeignKey("analysis_runs.id", ondelete="SET NULL"))
    n_estimates: Mapped[int] = mapped_column(Integer, default=0)

    database: Mapped[AeroDatabase] = relationship(back_populates="runs")
    __table_args__ = (UniqueConstraint("database_id", "run_id"),)
