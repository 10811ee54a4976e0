"""Particles on the GPU: the closed-form simulation, bounds and the light volume fit, and the
back-to-front sort that feeds the particle draw (issue 12: the GPU-driven frame)."""
