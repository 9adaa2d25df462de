"""A real ``fleetrec serve`` on loopback, for tests where the network itself is under test."""

from fleetrec.live import live_server

__all__ = ["live_server"]
