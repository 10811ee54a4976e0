"""How consumers sample the PSM (shaders/shadows/psm/sample.glsl): the propagated array on one
texture unit and the PsmSample block (app/shadows/psm/constants.py), written by the technique."""
from __future__ import annotations

from app.shadows.technique import TextureBinding


class PsmBinding(TextureBinding):
    technique = "psm"
    glsl = "shadows/psm/sample.glsl"
    sampler = "u_psm"
