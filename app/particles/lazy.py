"""The frame's numpy particles, evaluated only when a consumer asks (issue 12, item 1).

The GPU simulation (app/particles/simulate.py) writes ``particles.buffer`` every frame; the numpy
closed form (app.scene.ParticleSystem) runs only for a consumer that reads positions on the CPU
(today the opaque shadow map's fit, the CPU sort and the PSM volume fit, the accuracy and
reference code). ``count`` comes from the emitters and never evaluates anything.
"""
from __future__ import annotations

from app.scene import Particles

_OWN = ("_system", "_time", "evaluated")


class LazyParticles(Particles):
    """An app.scene.Particles whose arrays are those of ``system.at(time, reuse=True)``, made on
    first use (so, like the renderer's, valid until the system's next at(reuse=True))."""

    def __init__(self, system, time: float):  # no dataclass __init__: the arrays come later
        self._system, self._time = system, float(time)
        self.evaluated = False

    @property
    def count(self) -> int:
        return self._system.count

    def conservative_bounds(self):
        """The emitters' analytic bound (ParticleSystem.conservative_bounds): no particle is evaluated."""
        return self._system.conservative_bounds

    def max_alpha(self) -> float:
        return self._system.max_alpha

    def _evaluate(self) -> None:
        if not self.evaluated:
            p = self._system.at(self._time, reuse=True)
            self.__dict__.update(position=p.position, radius=p.radius, alpha=p.alpha, color=p.color,
                                 records=p.records, axes=p.axes, runs=p.runs)
            self.evaluated = True

    def __getattr__(self, name):  # only reached for what __dict__ lacks: the arrays before evaluation
        if name in _OWN or name.startswith("__"):
            raise AttributeError(name)
        self._evaluate()
        return self.__dict__[name] if name in self.__dict__ else super().__getattribute__(name)

    # The derived views read class-level defaults (None) until evaluation: evaluate first.
    def gpu_records(self):
        self._evaluate()
        return super().gpu_records()

    def position_axes(self):
        self._evaluate()
        return super().position_axes()

    def radius_runs(self):
        self._evaluate()
        return super().radius_runs()
