"""The Alembic environment and versions of fleetrec's schema, shipped in the wheel.

``fleetrec db upgrade`` (``server.db.upgrade``) runs them from the installed package; from a
checkout ``alembic -x db=URL upgrade head`` does the same with ``alembic.ini`` beside this folder.
"""
