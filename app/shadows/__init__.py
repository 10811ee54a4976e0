"""Particle shadows: the interface every technique implements and its registry (technique.py),
the one pipeline pass that runs the selected technique (passes.py), one package per technique
(psm/, external/, off/; their GLSL under shaders/shadows/<name>/), the raster splat two of them
share (raster_splat.py), and any technique sampled at world points (sampling.py) and measured
against the exact reference (accuracy.py)."""
