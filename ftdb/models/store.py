"""Leases on the time-history store: a running writer announces itself before it writes."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from ftdb.models.base import Base, utcnow


class StoreLease(Base):
    """A running ingest's announcement (``ftdb.leases``): while it is live (``expires_at``
    ahead, renewed by the holder; its process alive when it runs on this host) ``ftdb store
    gc`` keeps every file modified since ``started_at``. Released (deleted) after the
    holder's commit or rollback; a killed holder's lease lapses at ``expires_at``."""

    __tablename__ = "store_leases"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    purpose: Mapped[str] = mapped_column(String(300), default="")
    holder: Mapped[str] = mapped_column(String(100), default="")
    host: Mapped[str] = mapped_column(String(255), default="")
    pid: Mapped[int] = mapped_column(Integer, default=0)
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(index=True)
