"""Users with roles (and their dashboard passwords), and the audit log of every change."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import Boolean, ForeignKey, Index, Integer, String, false
from sqlalchemy.orm import Mapped, mapped_column

from ftdb.models.base import Base, JsonDict, utcnow


class User(Base):
    """A person who ingests, labels or reviews; role is one of ftdb.vocab.ROLES.

    ``login``: on SQLite the OS login that may act under this name (None: only the login of
    the same name); on PostgreSQL the name is the database role itself. A ``disabled`` user
    keeps their history but may not change anything."""

    __tablename__ = "users"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    role: Mapped[str] = mapped_column(String(20), default="engineer")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    login: Mapped[str | None] = mapped_column(String(100))
    disabled: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())


class UserPassword(Base):
    """A user's dashboard password as an argon2 hash (never the password). A table of its
    own so that on PostgreSQL only admins (and the dashboard's login) can read it."""

    __tablename__ = "user_passwords"
    user_id: Mapped[int] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), primary_key=True
    )
    hash: Mapped[str] = mapped_column(String(255))
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)


class AuditEntry(Base):
    """One change to the catalog: who (the acting user and the real login), when, what."""

    __tablename__ = "audit_log"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(default=utcnow)
    user_id: Mapped[int | None] = mapped_column(ForeignKey("users.id"))
    user_name: Mapped[str] = mapped_column(String(100))
    login: Mapped[str | None] = mapped_column(String(100))
    entity: Mapped[str] = mapped_column(String(50))
    entity_id: Mapped[int] = mapped_column(Integer)
    action: Mapped[str] = mapped_column(String(20))
    changes: Mapped[JsonDict] = mapped_column(default=dict)

    __table_args__ = (Index("ix_audit_log_entity", "entity", "entity_id"),)
