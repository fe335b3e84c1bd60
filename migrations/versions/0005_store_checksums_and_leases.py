"""store file checksums and ingest leases (verified reads, safe gc)

Store files are checked against their content address (the SHA-256 in the key, also kept in
``record_files.sha256``); this revision adds the leases a running ingest takes so that
``ftdb store gc`` leaves its files alone.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-22 08:30:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "store_leases",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("purpose", sa.String(length=300), nullable=False),
        sa.Column("holder", sa.String(length=100), nullable=False),
        sa.Column("host", sa.String(length=255), nullable=False),
        sa.Column("pid", sa.Integer(), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("expires_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_store_leases")),
    )
    op.create_index(
        op.f("ix_store_leases_expires_at"), "store_leases", ["expires_at"], unique=False
    )


def downgrade() -> None:
    op.drop_index(op.f("ix_store_leases_expires_at"), table_name="store_leases")
    op.drop_table("store_leases")
