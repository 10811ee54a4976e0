"""How consumers sample the PSM (shaders/shadows/psm/sample.glsl): the propagated array on one
texture unit and the PsmSample block (app/shadows/psm/constants.py), written by the technique."""
from __future__ import annotations

from app.gpu.uniforms import write_uniform
from app.shadows.technique import ParticleShadowBinding


class PsmBinding(ParticleShadowBinding):
    technique = "psm"
    glsl = "shadows/psm/sample.glsl"

    def __init__(self, texture, params):
        self.texture = texture
        self.params = params  # BlockBuffer of PsmSample, written for this frame

    def bind(self, program, first_unit: int) -> int:
        self.texture.use(first_unit)
        write_uniform(program, "u_psm", first_unit)
        self.params.bind()
        return 1
