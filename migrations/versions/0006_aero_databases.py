"""aerodynamic databases built from flight estimates

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-22 08:30:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "aero_databases",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("aircraft_id", sa.Integer(), nullable=False),
        sa.Column("configuration", sa.String(length=100), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("status", sa.String(length=10), nullable=False),
        sa.Column("warnings", sa.JSON(), nullable=False),
        sa.Column("axes", sa.JSON(), nullable=False),
        sa.Column("tables", sa.JSON(), nullable=False),
        sa.Column("points", sa.JSON(), nullable=False),
        sa.Column("settings", sa.JSON(), nullable=False),
        sa.Column("validation", sa.JSON(), nullable=False),
        sa.Column("code_version", sa.String(length=100), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("created_by", sa.String(length=100), nullable=False),
        sa.ForeignKeyConstraint(
            ["aircraft_id"], ["aircraft.id"],
            name=op.f("fk_aero_databases_aircraft_id_aircraft"), ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_aero_databases")),
        sa.UniqueConstraint(
            "aircraft_id", "configuration", "version",
            name=op.f("uq_aero_databases_aircraft_id_configuration_version"),
        ),
    )  # fmt: skip
    op.create_table(
        "aero_database_runs",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("database_id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=True),
        sa.Column("n_estimates", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["database_id"], ["aero_databases.id"],
            name=op.f("fk_aero_database_runs_database_id_aero_databases"), ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["run_id"], ["analysis_runs.id"],
            name=op.f("fk_aero_database_runs_run_id_analysis_runs"), ondelete="SET NULL",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_aero_database_runs")),
        sa.UniqueConstraint(
            "database_id", "run_id", name=op.f("uq_aero_database_runs_database_id_run_id")
        ),
    )  # fmt: skip


def downgrade() -> None:
    op.drop_table("aero_database_runs")
    op.drop_table("aero_databases")
