"""The particle-shadow interface: what every technique (psm.mode value) implements, and the
registry that maps psm.mode values to techniques.

A technique, made by the pass (app/shadows/passes.py) with ``cls(ctx, shaders)``:
  ``needed(frame)``     (a classmethod) False when it has nothing to build this frame;
  ``build(frame)``      runs its GPU steps for the frame's particles and light (each in a
                        ``frame.step(...)`` scope), writes its own resources to the frame and
                        returns a ParticleShadowBinding;
  ``memory_bytes()``    the GPU memory of what it holds now (textures and buffers), in bytes;
  ``planned_memory_bytes(settings, count)``  (a classmethod) what ``memory_bytes()`` will be
                        once it has built a frame of ``count`` particles with ``settings``,
                        known before anything is allocated (the compare mode's budget check);
  ``release()``         frees all of it.
Class attributes: ``mode`` (its psm.mode value), ``settings_group`` and ``settings_keys`` (the
settings that change what it builds), ``writes`` (frame resources besides particle_shadow),
``debug_views`` (names of the views in app/ui/debug_views.py that show those resources).

A binding (what frame['particle_shadow'] holds, read by the composite, the particles and the
debug views) names the technique's GLSL file, which implements the one entry
``float particle_transmittance(vec3 world)`` and declares only its own samplers; consumers
include it as ``shadows/technique.glsl`` (``binding.includes``) and call
``binding.bind(program, first_unit)``, which returns the texture units it used.

Adding a technique: a package ``app/shadows/<name>/`` whose ``technique.py`` defines a
ParticleShadowTechnique subclass decorated with ``@register``, its GLSL under
``shaders/shadows/<name>/``, its tests under ``tests/shadows/<name>/``, and its value among the
psm.mode choices of app/settings.py. ``techniques()`` finds the package by itself.
"""
from __future__ import annotations

import importlib
import importlib.util
import pkgutil
from pathlib import Path

from app.errors import GpuError
from app.gpu.uniforms import write_uniform
from app.settings import lookup

# Shaders that sample the particle shadow include this name; the frame's technique says which
# file implements it (ShaderLibrary includes=...), so a consumer never names a technique.
GLSL_ENTRY = "shadows/technique.glsl"
MODE_OFF = "off"  # the technique that casts no particle shadow
MIB = 1 << 20

_REGISTRY: dict[str, type] = {}  # psm.mode value -> technique class
_discovered = False
_ordered: tuple = ((), {})  # (the registry's items, techniques() of them): the pass asks every frame


class ParticleShadowBinding:
    """How consumers sample one technique's result. Subclasses set ``technique`` and ``glsl``
    and bind their textures and parameters in ``bind``."""

    technique: str = ""  # the psm.mode value of the technique that made it
    glsl: str = ""  # the file that implements particle_transmittance()

    @property
    def includes(self) -> dict:
        return {GLSL_ENTRY: self.glsl}

    def bind(self, program, first_unit: int) -> int:
        raise NotImplementedError


class TextureBinding(ParticleShadowBinding):
    """A binding of one texture, sampled through the uniform ``sampler``, and one parameter
    block (a BlockBuffer the technique wrote for this frame)."""

    sampler: str = ""

    def __init__(self, texture, params):
        self.texture = texture
        self.params = params

    def bind(self, program, first_unit: int) -> int:
        self.texture.use(first_unit)
        write_uniform(program, self.sampler, first_unit)
        self.params.bind()
        return 1


class ParticleShadowTechnique:
    """One particle-shadow technique (see the module doc); subclasses register themselves."""

    mode: str = ""
    settings_group: str = "psm"
    settings_keys: tuple = ()
    sized_by: tuple = ("psm.resolution",)  # the settings that size its GPU objects (named when they cannot be made)
    writes: tuple = ()
    debug_views: tuple = ()

    def __init__(self, ctx, shaders):
        self.ctx = ctx
        self.shaders = shaders

    @classmethod
    def needed(cls, frame) -> bool:
        """False when there is nothing to build (the renderer's neutral binding then stands)."""
        return frame.particles.count > 0

    def build(self, frame) -> ParticleShadowBinding:
        raise NotImplementedError

    def memory_bytes(self) -> int:
        raise NotImplementedError

    @classmethod
    def planned_memory_bytes(cls, settings, count: int) -> int:
        """``memory_bytes()`` after building a frame of ``count`` (> 0) particles with ``settings``,
        from the sizes the build allocates by (tests/shadows/test_planned_memory.py holds them equal)."""
        raise NotImplementedError

    def release(self) -> None:
        """Free every GL object this technique holds."""


def check_budget(ctx, need_bytes: int, describe: str, budget_mb: int, resolution: int, layers: int = 1,
                 depth_slices: int = 1) -> None:
    """Refuse a technique's textures over the memory budget or the GPU's limits, before
    anything is allocated (every technique's textures answer to psm.memory_budget_mb)."""
    if need_bytes > budget_mb * MIB:
        raise GpuError(f"{describe} needs {need_bytes / MIB:.1f} MiB of GPU memory, over "
                       f"psm.memory_budget_mb={budget_mb}: lower psm.resolution or psm.depth, or raise psm.memory_budget_mb")
    max_size = ctx.info.get("GL_MAX_TEXTURE_SIZE", 0)
    if resolution > max_size:
        raise GpuError(f"psm.resolution={resolution} exceeds this GPU's largest texture ({max_size})")
    max_layers = ctx.info.get("GL_MAX_ARRAY_TEXTURE_LAYERS", 0)
    if layers > max_layers:
        raise GpuError(f"psm.depth={depth_slices} needs {layers} array layers; this GPU allows {max_layers}")


def register(cls: type) -> type:
    """Class decorator: ``cls`` serves psm.mode = ``cls.mode``."""
    other = _REGISTRY.get(cls.mode)
    if other is not None and other is not cls:
        raise ValueError(f"psm.mode={cls.mode!r} is served by {other.__qualname__} already")
    _REGISTRY[cls.mode] = cls
    return cls


def techniques() -> dict[str, type]:
    """psm.mode value -> technique class, for every package of app/shadows with a technique.py
    (imported on the first call; the pass asks every frame), in the order of the psm.mode
    choices of app/settings.py (the order the pass declares their writes in), others after."""
    global _discovered, _ordered
    if not _discovered:
        for info in pkgutil.iter_modules([str(Path(__file__).parent)]):
            name = f"app.shadows.{info.name}.technique"
            if info.ispkg and importlib.util.find_spec(name) is not None:
                importlib.import_module(name)
        _discovered = True
    items = tuple(_REGISTRY.items())
    if items != _ordered[0]:
        order = lookup("psm.mode").choices
        _ordered = (items, dict(sorted(items, key=lambda kv: order.index(kv[0]) if kv[0] in order else len(order))))
    return dict(_ordered[1])


def technique_class(mode: str) -> type:
    found = techniques()
    if mode not in found:
        raise KeyError(f"psm.mode={mode!r}: no particle-shadow technique serves it (have {', '.join(sorted(found))})")
    return found[mode]
