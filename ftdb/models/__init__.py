"""The catalog schema. Every model module is imported here so Alembic sees all tables."""

from ftdb.models.aero import AeroDatabase, AeroDatabaseRun
from ftdb.models.aircraft import Aircraft, Configuration
from ftdb.models.analysis import AnalysisRun, DragPolar, Estimate, InputDesign, Review, RunInput
from ftdb.models.base import Base, utcnow
from ftdb.models.campaign import Campaign, TestPoint
from ftdb.models.flight import Channel, Flight, Record, RecordFile
from ftdb.models.maneuver import CheckResult, Maneuver
from ftdb.models.people import AuditEntry, User
from ftdb.models.store import StoreLease

__all__ = [
    "AeroDatabase",
    "AeroDatabaseRun",
    "Aircraft",
    "AnalysisRun",
    "AuditEntry",
    "Base",
    "Campaign",
    "Channel",
    "CheckResult",
    "Configuration",
    "DragPolar",
    "Estimate",
    "Flight",
    "InputDesign",
    "Maneuver",
    "Record",
    "RecordFile",
    "Review",
    "RunInput",
    "StoreLease",
    "TestPoint",
    "User",
    "utcnow",
]
