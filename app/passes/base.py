"""The pass interface. A pass owns its GL resources and programs, reads named inputs from the
frame and writes named outputs to it; passes never reach into each other.

Frame resources (name -> object) the built-in passes agree on:

  particles.buffer     Buffer of particles.count records: vec4(position, radius), vec4(color, alpha)
  shadow.depth         opaque shadow map (depth texture); shadow.matrix: world -> light clip (4x4 f32)
  gbuffer.depth        depth texture of the opaque pass (particles depth-test against it)
  gbuffer.linear_depth R32F view-space depth (> 0), 0 where there is no surface (sky)
  gbuffer.normal       RGBA16F world-space normal (xyz)
  gbuffer.albedo       RGBA8 albedo
  gbuffer.position     RGBA32F world position, w = 1 on surfaces, 0 for sky
  particle_shadow      an object with bind(program, first_unit) -> units used; the GLSL side is
                       shaders/psm/sample.glsl: float particle_transmittance(vec3 world_pos)
  ao                   R-channel texture of render.size, 1 = unoccluded
  hdr                  RGBA16F lit scene (composite, then particles blended over it)
  color                RGBA8 final image (sRGB-encoded), what captures and the window show
"""
from __future__ import annotations

import struct
import weakref
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import moderngl
import numpy as np
from moderngl import Uniform

from app.gpu.programs import ShaderLibrary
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


@dataclass
class Frame:
    ctx: moderngl.Context
    settings: Any  # app.settings.Settings
    scene: Any  # app.scene.Scene
    time: float
    size: tuple  # (w, h) render.size
    camera: CameraState
    light_dir: np.ndarray  # unit, the way light travels
    particles: Any  # app.scene.Particles
    timers: GpuTimers
    index: int = 0
    resources: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)  # non-timing facts a pass reports (memory, counts)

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
    name: str = "pass"
    reads: tuple = ()
    writes: tuple = ()
    # True when execute() opens its own frame.step() scopes; the pass total is then their sum.
    times_own_steps: bool = False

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

    def __init__(self):
        self.key = None
        self.objects: list = []

    def stale(self, key) -> bool:
        return key != self.key

    def reset(self, key):
        self.release()
        self.key = key

    def keep(self, obj):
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


def fullscreen_triangle(ctx: moderngl.Context, program) -> moderngl.VertexArray:
    """A VAO with no buffers: shaders/common/fullscreen.vert makes the triangle from gl_VertexID."""
    return ctx.vertex_array(program, [])


class FullscreenDraw:
    """A fragment shader over the whole target; its VAO follows hot reloads of the program."""

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, fragment: str, defines: dict | None = None):
        self.ctx = ctx
        self.handle = shaders.program("common/fullscreen.vert", fragment, defines=defines)
        self.vao = None
        self._generation = None

    @property
    def program(self):
        return self.handle.program

    def render(self):
        if self._generation != self.handle.generation:
            if self.vao is not None:
                self.vao.release()
            self.vao = fullscreen_triangle(self.ctx, self.handle.program)
            self._generation = self.handle.generation
        self.vao.render(vertices=3)

    def release(self):
        if self.vao is not None:
            self.vao.release()
            self.vao = None


# id(program) -> {name: [uniform or None, bytes last written]}, dropped with the program.
# Uniforms are program state, so a value whose bytes equal the last ones written is not sent
# again; every pass sets its uniforms through write_uniform, which keeps this true (a rebuilt
# program is a new key).
_UNIFORMS: dict = {}


def write_uniform(program, name: str, value) -> None:
    """Set a uniform if the program uses it (drivers strip unused ones), unless it already holds
    exactly these bytes."""
    names = _UNIFORMS.get(id(program))
    if names is None:
        names = _UNIFORMS[id(program)] = {}
        weakref.finalize(program, _UNIFORMS.pop, id(program), None)
    slot = names.get(name)
    if slot is None:
        u = program.get(name, None)
        slot = names[name] = [u, None, _packer(u) if isinstance(u, Uniform) else None]
    u = slot[0]
    if u is None:
        return
    if slot[2] is None:  # a block's binding (a storage or uniform block): always set
        u.value = value
        return
    if isinstance(value, np.ndarray):
        data = np.ascontiguousarray(value, dtype=np.float32 if value.dtype.kind == "f" else value.dtype).tobytes()
    else:
        data = slot[2](value)
    if data != slot[1]:
        u.write(data)
        slot[1] = data


def _packer(u):
    """value -> the bytes moderngl's ``Uniform.value = value`` writes (its packing, made once)."""
    pack = struct.Struct(u.fmt).pack
    if u.array_length > 1:
        if u.dimension > 1:
            return lambda value: b"".join(pack(*row) for row in value)
        return lambda value: b"".join(pack(item) for item in value)
    if u.dimension > 1:
        return lambda value: pack(*value)
    return pack
