"""Alembic environment and versions of the fleetrec schema (``fleetrec db upgrade``)."""
