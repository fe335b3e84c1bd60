"""run inputs keep a note of a deleted maneuver

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-22 05:35:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column("run_inputs", sa.Column("removed", sa.Text(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("run_inputs") as batch:
        batch.drop_column("removed")
