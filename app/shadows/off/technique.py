"""psm.mode=off: transmittance 1 everywhere (shaders/shadows/off/sample.glsl); no GPU work, no
textures. OFF_BINDING is also the renderer's neutral frame['particle_shadow'] when the pass
does not run (no particles)."""
from __future__ import annotations

from app.shadows.technique import MODE_OFF, ParticleShadowBinding, ParticleShadowTechnique, register


class OffBinding(ParticleShadowBinding):
    technique = MODE_OFF
    glsl = "shadows/off/sample.glsl"

    def bind(self, program, first_unit: int) -> int:
        return 0


OFF_BINDING = OffBinding()


@register
class OffTechnique(ParticleShadowTechnique):
    mode = MODE_OFF

    @classmethod
    def needed(cls, frame) -> bool:
        return False

    def build(self, frame) -> ParticleShadowBinding:
        return OFF_BINDING

    def memory_bytes(self) -> int:
        return 0

    @classmethod
    def planned_memory_bytes(cls, settings, count: int) -> int:
        return 0
