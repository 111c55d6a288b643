"""Failure anatomy: why each evaluated dialogue failed (causes.py, docs/reference.md) and the
recording of every final-evaluation dialogue (record.py)."""
