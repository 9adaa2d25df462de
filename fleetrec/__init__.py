"""fleetrec: the command line and the offline jobs that compose simulator, server and robots."""

__version__ = "0.1.0"
