"""Constraint builders: each returns (A, b) for A qdd = b."""
