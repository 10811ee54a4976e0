"""How consumers sample the PSM (shaders/shadows/psm/sample.glsl): the propagated array on one
texture unit, the PsmSample block (app/shadows/psm/constants.py), written by the technique, and
the PsmVolume block the GPU fit wrote (app/particles/fit.py)."""
from __future__ import annotations

from app.shadows.technique import TextureBinding


class PsmBinding(TextureBinding):
    technique = "psm"
    glsl = "shadows/psm/sample.glsl"
    sampler = "u_psm"

    def __init__(self, texture, params, volume):
        super().__init__(texture, params)
        self.volume = volume

    def bind(self, program, first_unit: int) -> int:
        self.volume.bind()
        return super().bind(program, first_unit)
