"""The benchmarks behind ``fleetrec bench``: each prints JSON figures, never a pass or a fail.

Each ``fleetrec bench TARGET`` imports its module here on demand (``sim``, ``cli``, ``server``,
``app``, ``knn``, ``ui``, ``reload``); the C kernel that ``bench sim`` runs beside numba's is
``csrc/bounce.c`` and the Lua script of ``bench server --generator wrk`` is ``lua/trial.lua``, both
shipped as package data.
"""
