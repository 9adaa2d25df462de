"""The SQL side: engine, table models and the Alembic-managed schema."""
