"""psm.mode=off: no particle shadow (technique.py)."""
