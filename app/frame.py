"""The frame and the pass interface. A pass owns its GL resources and programs, reads named inputs from the
frame and writes named outputs to it; passes never reach into each other.

Frame resources (name -> object) the built-in passes agree on:

  particles.buffer     Buffer of particles.count records: vec4(position, radius), vec4(color, alpha),
                       written on the GPU by the renderer's simulate step (app/particles/simulate.py)
  shadow.depth         opaque shadow map (depth texture); shadow.matrix: world -> light clip (4x4 f32)
  gbuffer.depth        depth texture of the opaque pass (particles depth-test against it)
  gbuffer.linear_depth R32F view-space depth (> 0), 0 where there is no surface (sky)
  gbuffer.normal       RGBA16F world-space normal (xyz)
  gbuffer.albedo       RGBA8 albedo
  gbuffer.position     RGBA32F world position, w = 1 on surfaces, 0 for sky
  particle_shadow      the technique's binding (app/shadows/technique.py): bind(program, first_unit)
                       -> units used, includes (its GLSL file as shadows/technique.glsl, which
                       implements float particle_transmittance(vec3 world_pos)), technique
  ao                   R-channel texture of render.size, 1 = unoccluded
  hdr                  RGBA16F lit scene (composite, then particles blended over it)
  color                RGBA8 final image (sRGB-encoded), what captures and the window show
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import moderngl
import numpy as np

from app import math3d
from app.gpu.programs import ShaderLibrary
from app.gpu.state import NEUTRAL, PipelineState
from app.gpu.timers import GpuTimers


@dataclass(frozen=True)
class CameraState:
    view: np.ndarray  # 4x4 f32, row-vector layout (see app/math3d.py)
    proj: np.ndarray
    eye: np.ndarray
    near: float
    far: float
    fov_y_deg: float

    @cached_property
    def view_proj(self) -> np.ndarray:
        return (self.view @ self.proj).astype(np.float32)

    @cached_property
    def inv_view_proj(self) -> np.ndarray:
        """Clip space back to world (inverted in float64 from view @ proj), same layout."""
        return np.linalg.inv(self.view.astype(np.float64) @ self.proj.astype(np.float64)).astype(np.float32)


@dataclass
class Frame:
    ctx: moderngl.Context
    settings: Any  # app.settings.Settings
    scene: Any  # app.scene.Scene
    time: float
    size: tuple  # (w, h) render.size
    camera: CameraState
    light_dir: np.ndarray  # unit, the way light travels
    # app.scene.Particles: the numpy reference of particles.buffer; the renderer's is an
    # app.particles.lazy.LazyParticles, evaluated only when a consumer reads its arrays
    particles: Any
    timers: GpuTimers
    index: int = 0
    resources: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)  # non-timing facts a pass reports (memory, counts)
    # (3,3) rows right, up, forward = light_dir: the grid of every light-space map (the shadow
    # map, the PSM volume). The renderer's math3d.LightBasis, which turns continuously as the
    # light moves; left out, math3d.light_basis(light_dir).
    light_basis: np.ndarray | None = None

    def __post_init__(self):
        if self.light_basis is None:
            self.light_basis = math3d.light_basis(self.light_dir)

    def __getitem__(self, name):
        try:
            return self.resources[name]
        except KeyError:
            raise KeyError(f"frame resource '{name}' was not written by any pass that ran") from None

    def __setitem__(self, name, value):
        self.resources[name] = value

    def step(self, name: str):
        """GPU-timed scope for a step of a pass ('psm.clear'); flat, never nested."""
        return self.timers.scope(name)


class Pass:
    """A step of the frame. ``reads``/``writes`` name frame resources (checked when the
    pipeline is built, app/renderer.py); ``state`` is the fixed-function state the renderer
    applies before ``execute`` (a pass whose steps differ applies theirs itself)."""

    name: str = "pass"
    reads: tuple = ()
    writes: tuple = ()
    state: PipelineState = NEUTRAL
    # True when execute() opens its own frame.step() scopes; the pass total is then their sum.
    times_own_steps: bool = False
    # The settings that size this pass's GPU objects: named when the GPU cannot make them.
    sized_by: tuple = ("render.size",)

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary):
        self.ctx = ctx
        self.shaders = shaders

    def needed(self, frame: Frame) -> bool:
        """False when the scene or the settings make this pass unnecessary (it then does not run)."""
        return True

    def execute(self, frame: Frame) -> None:
        raise NotImplementedError

    def release(self) -> None:
        """Free every GL object this pass owns."""


class Resources:
    """GL objects of a pass, rebuilt when their key (sizes, formats) changes; released together."""

    # GL objects kept by any Resources so far: the renderer asks the driver for GL_OUT_OF_MEMORY
    # (reported through glGetError, not raised) only after a pass that made some.
    made = 0

    def __init__(self):
        self.key = None
        self.objects: list = []

    def stale(self, key) -> bool:
        return key != self.key

    def reset(self, key):
        self.release()
        self.key = key

    def keep(self, obj):
        Resources.made += 1
        self.objects.append(obj)
        return obj

    def release(self):
        framebuffers = [o for o in self.objects if isinstance(o, moderngl.Framebuffer)]
        if framebuffers:
            # moderngl 5.13 re-binds the last framebuffer it used when it makes a new one, even
            # a released one (GL_INVALID_OPERATION): bind framebuffer 0 before releasing ours.
            framebuffers[0].ctx.detect_framebuffer(0).use()
        for o in reversed(self.objects):
            o.release()
        self.objects.clear()
        self.key = None
