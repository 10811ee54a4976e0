"""psm.mode=external: the Crytek-style 2D translucency map the talk compares PSM with (technique.py)."""
