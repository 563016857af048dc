"""Reproductions of the proposal's experiments that need the whole runtime (robots + controller)."""
