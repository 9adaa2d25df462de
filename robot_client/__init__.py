"""fleetrec robot_client package (see the README's architecture section)."""
