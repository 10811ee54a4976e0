"""psm.mode=fom: Fourier Opacity Mapping (technique.py)."""
