"""The particle-shadow pass: the one place the pipeline meets the techniques (app/shadows/technique.py).

Each frame it builds the technique psm.mode selects (made on first use, kept while the mode
stays, released when it changes), writes its binding to frame['particle_shadow'] and its GPU
memory to frame.stats['psm.memory_bytes']. Its declared writes are particle_shadow and every
registered technique's writes, so a technique added later is covered without editing this file.
"""
from __future__ import annotations

from app.frame import Frame, Pass
from app.shadows.technique import technique_class, techniques


class _TechniqueWrites:
    """``writes`` of the pass class and its instances: read from the registry when asked."""

    def __get__(self, obj, owner=None) -> tuple:
        names = ["particle_shadow"]
        for cls in techniques().values():
            names += [w for w in cls.writes if w not in names]
        return tuple(names)


class ParticleShadowPass(Pass):
    name = "psm"
    reads = ("particles.buffer", "particles.bounds")
    writes = _TechniqueWrites()
    times_own_steps = True

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.technique = None

    def needed(self, frame: Frame) -> bool:
        return technique_class(frame.settings["psm.mode"]).needed(frame)

    @property
    def sized_by(self) -> tuple:
        return self.technique.sized_by if self.technique is not None else ("psm.mode",)

    def execute(self, frame: Frame):
        cls = technique_class(frame.settings["psm.mode"])
        if type(self.technique) is not cls:
            self.release()
            self.technique = cls(self.ctx, self.shaders)
        frame["particle_shadow"] = self.technique.build(frame)
        frame.stats["psm.memory_bytes"] = self.technique.memory_bytes()

    def release(self):
        if self.technique is not None:
            self.technique.release()
        self.technique = None
