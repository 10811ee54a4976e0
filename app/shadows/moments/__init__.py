"""psm.mode=moments: moment-based transmittance maps (technique.py)."""
