"""The file and wire formats every package shares, and the rule for seeds.

A leaf: it imports nothing of ours, and simulator, server, robot_client and fleetrec import it.
"""

from formats.seeds import derive_seed, stream

__all__ = ["derive_seed", "stream"]
