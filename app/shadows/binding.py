"""The sampling side of particle shadows (shaders/shadows/psm/sample.glsl), as bound for each mode.

A ParticleShadowBinding is what the PSM / external pass writes to frame['particle_shadow'];
the composite and particle passes call ``bind`` on their programs. ``NoParticleShadow`` is
psm.mode=off: both samplers still get a (1x1) texture of their own type, because GL refuses a
draw where two sampler types share a unit.
"""
from __future__ import annotations

import numpy as np

from app.gpu.uniforms import write_uniform

MODE_OFF, MODE_PSM, MODE_EXTERNAL = 0, 1, 2
# Shaders that sample the particle shadow include this name; the frame's technique says which
# file implements it (ShaderLibrary includes=...), so a consumer never names a technique.
GLSL_ENTRY = "shadows/technique.glsl"


class ParticleShadowBinding:
    def __init__(self, mode: int, psm_texture, translucency_texture, matrix: np.ndarray,
                 depth_slices: int = 1, optical_depth: bool = False, bias_slices: float = 0.0):
        self.mode = mode
        self.psm_texture = psm_texture
        self.translucency_texture = translucency_texture
        self.matrix = np.asarray(matrix, np.float32)
        self.depth_slices = depth_slices
        self.optical_depth = optical_depth
        self.bias_slices = bias_slices

    UNITS = 2
    # The GLSL file that implements float particle_transmittance(vec3 world) for this binding.
    glsl = "shadows/psm/sample.glsl"

    @property
    def technique(self) -> str:
        """The particle-shadow technique that made this binding (a psm.mode value)."""
        return {MODE_OFF: "off", MODE_PSM: "psm", MODE_EXTERNAL: "external"}[self.mode]

    @property
    def includes(self) -> dict:
        return {GLSL_ENTRY: self.glsl}

    def bind(self, program, first_unit: int) -> int:
        self.psm_texture.use(first_unit)
        self.translucency_texture.use(first_unit + 1)
        write_uniform(program, "u_psm", first_unit)
        write_uniform(program, "u_translucency", first_unit + 1)
        write_uniform(program, "u_ps_mode", self.mode)
        write_uniform(program, "u_ps_matrix", self.matrix)
        write_uniform(program, "u_psm_depth", int(self.depth_slices))
        write_uniform(program, "u_psm_optical_depth", int(self.optical_depth))
        write_uniform(program, "u_ps_bias_slices", float(self.bias_slices))
        return self.UNITS


class NoParticleShadow:
    """psm.mode=off: particle_transmittance() returns 1; owns two 1x1 dummy textures."""

    def __init__(self, ctx):
        self.array = ctx.texture_array((1, 1, 1), 4, data=b"\xff\xff\xff\xff")
        self.plain = ctx.texture((1, 1), 1, data=b"\xff")
        self.binding = ParticleShadowBinding(MODE_OFF, self.array, self.plain, np.eye(4, dtype=np.float32))

    def release(self):
        self.array.release()
        self.plain.release()
