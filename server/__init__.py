"""fleetrec server package (see the README's architecture section)."""
