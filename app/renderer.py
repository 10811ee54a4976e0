"""The frame: scene + settings -> named passes -> final image and GPU timings.

``default_pipeline()`` is the list of passes in the order they run. When the pipeline is
built, every resource a pass ``reads`` must be written by the renderer (``RENDERER_WRITES``)
or by a pass before it, or building fails with a message naming both. Before each pass runs
the renderer applies the pass's declared ``state`` (app/gpu/state.py); after the frame, the
neutral state. A pass whose ``needed(frame)`` is False (psm.mode=off, ssao.enabled=false, no
particles) is not run; what it would have written keeps the renderer's neutral default (no
particle shadow, AO = 1) so readers need no special case. With ``debug`` a pass that writes a
resource it did not declare fails at once, as does a GL error.

Before the passes the renderer simulates the particles on the GPU (app/particles/simulate.py,
timed as ``simulate``) into ``particles.buffer``; ``frame.particles``, their numpy reference,
is evaluated only if a pass reads its arrays (app/particles/lazy.py).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass

import moderngl
import numpy as np

from app import math3d
from app.errors import GpuError, PsmlabError
from app.gpu.context import check_capabilities
from app.gpu.interface import forget_block_bindings
from app.gpu.programs import ShaderLibrary
from app.gpu.state import NEUTRAL, forget_applied
from app.gpu.timers import GpuTimers
from app.meshes import receiver_vertices
from app.frame import CameraState, Frame, Resources
from app.passes.composite import CompositePass
from app.passes.geometry import GeometryPass
from app.passes.output import OutputPass
from app.shadows.off.technique import OFF_BINDING
from app.passes.particles import ParticlesPass
from app.particles.bounds import ParticleBoundsPass
from app.shadows.passes import ParticleShadowPass
from app.passes.shadow_map import ShadowMapPass
from app.profile import resolution_for, resolve
from app.particles.lazy import LazyParticles
from app.particles.simulate import ParticleSimulation
from app.ssao.passes import SsaoPass
from app.scene import EMITTER_SETTINGS, ParticleSystem, Scene, effective_emitters, light_direction
from app.settings import Settings


# What the renderer itself puts in every frame before the passes run (neutral defaults of the
# resources that optional passes overwrite: particle_shadow, ao).
RENDERER_WRITES = ("scene.mesh", "particles.buffer", "particles.count", "particle_shadow", "ao")


def default_pipeline() -> list[type]:
    """Pass classes in execution order."""
    return [ParticleBoundsPass, ShadowMapPass, GeometryPass, ParticleShadowPass, SsaoPass, CompositePass, ParticlesPass, OutputPass]


def describe_pipeline(passes) -> str:
    """The frame as plain text: each pass in order with what it reads (and from whom) and
    writes; docs/architecture.md shows this text (a test keeps it current)."""
    writer = {name: "renderer" for name in RENDERER_WRITES}
    lines = [f"renderer   writes {', '.join(RENDERER_WRITES)}"]
    for p in passes:
        reads = ", ".join(f"{r} <- {writer.get(r, '?')}" for r in p.reads) or "-"
        lines.append(f"{p.name:<10} reads  {reads}")
        lines.append(f"{'':<10} writes {', '.join(p.writes) or '-'}")
        for name in p.writes:
            writer[name] = p.name
    return "\n".join(lines)


class PipelineError(PsmlabError):
    """A pipeline whose passes' declared reads and writes do not connect."""


def check_resource_flow(passes) -> None:
    """Every read is written earlier (by the renderer or a pass before the reader)."""
    written = {name: "the renderer" for name in RENDERER_WRITES}
    for i, p in enumerate(passes):
        for name in p.reads:
            if name not in written:
                later = [q.name for q in passes[i + 1:] if name in q.writes]
                where = f"only the later pass '{later[0]}' writes it" if later else "no pass writes it"
                raise PipelineError(f"pass '{p.name}' reads '{name}', but {where} (pipeline: "
                                    f"{', '.join(q.name for q in passes)})")
        for name in p.writes:
            written.setdefault(name, f"pass '{p.name}'")


@dataclass
class OrbitCamera:
    """Orbit state; the window's mouse edits it, captures take the scene's."""

    target: np.ndarray
    distance: float
    yaw_deg: float
    pitch_deg: float
    fov_y_deg: float
    near: float
    far: float

    @classmethod
    def from_scene(cls, scene: Scene) -> "OrbitCamera":
        c = scene.camera
        return cls(np.asarray(c.target, np.float64), c.distance, c.yaw_deg, c.pitch_deg, c.fov_y_deg, c.near, c.far)

    def state(self, size) -> CameraState:
        """The matrices for ``size``; the same (immutable) object while nothing changed."""
        key = (*np.asarray(self.target, np.float64).tolist(), self.distance, self.yaw_deg, self.pitch_deg,
               self.fov_y_deg, self.near, self.far, *size)
        cached = self.__dict__.get("_state")
        if cached is not None and cached[0] == key:
            return cached[1]
        w, h = size
        eye = math3d.orbit_eye(self.target, self.distance, self.yaw_deg, self.pitch_deg)
        view = math3d.look_at(eye, self.target)
        proj = math3d.perspective(self.fov_y_deg, w / max(h, 1), self.near, self.far)
        state = CameraState(view, proj, eye, self.near, self.far, self.fov_y_deg)
        self.__dict__["_state"] = (key, state)
        return state


def _allocation_key(settings: Settings) -> dict:
    """What a refused allocation is remembered by: every setting but the animated time."""
    values = settings.as_dict()
    values.pop("render.time", None)
    return values


def _setting_text(value) -> str:
    return "x".join(str(v) for v in value) if isinstance(value, (tuple, list)) else str(value)


class Renderer:
    def __init__(self, ctx: moderngl.Context, scene: Scene, settings: Settings,
                 pipeline: list[type] | None = None, debug: bool = False, timers: bool = True):
        check_capabilities(ctx)  # a missing feature is one clear message, not a crash in a pass
        self.ctx = ctx
        self.debug = debug
        self.shaders = ShaderLibrary(ctx)
        self.timers = GpuTimers(ctx, enabled=timers)
        self.settings = settings.copy()
        self.resolution = resolution_for(ctx)  # which device profile `auto` reads on this GPU (app/profile.py)
        self._resolved = (None, -1, None, {})  # (settings object, its version, resolved copy, origins)
        self.scene = scene
        self.camera = OrbitCamera.from_scene(scene)
        self.frame_index = 0
        self.light_basis = math3d.LightBasis()  # turns with the light from frame to frame
        self.last_frame: Frame | None = None
        self.cpu_inputs_ms = 0.0  # the frame's setup before the passes (no per-particle work)
        self._white = ctx.texture((1, 1), 1, data=b"\xff")
        self._fb0 = None
        self._mesh = None
        self._mesh_scene = None
        self._particle_system = None
        self._particle_key = None
        self._particle_inputs = None  # (scene, particles.* settings) the emitters were made from
        self._refused: dict[str, tuple[dict, str]] = {}  # pass -> (the settings it could not be made for, why)
        self.passes = []
        self.simulation = ParticleSimulation(ctx, self.shaders)
        try:
            classes = pipeline or default_pipeline()
            check_resource_flow(classes)
            self.passes = [cls(ctx, self.shaders) for cls in classes]
        except BaseException:
            self.release()
            raise

    # -- inputs -----------------------------------------------------------------------------
    def set_scene(self, scene: Scene, reset_camera: bool = True):
        self.scene = scene
        self.light_basis = math3d.LightBasis()  # a new scene's first frame: as a fresh renderer's
        if reset_camera:
            self.camera = OrbitCamera.from_scene(scene)

    def pass_named(self, name: str):
        for p in self.passes:
            if p.name == name:
                return p
        raise KeyError(name)

    def _scene_mesh(self):
        if self._mesh_scene is not self.scene:
            if self._mesh is not None:
                self._mesh.release()
            self._mesh = self.ctx.buffer(receiver_vertices(self.scene).tobytes())
            self._mesh_scene = self.scene
        return self._mesh

    def particle_system(self) -> ParticleSystem:
        s = self.settings
        inputs = tuple(s[k] for k in EMITTER_SETTINGS)
        if self._particle_inputs is None or self._particle_inputs[0] is not self.scene or self._particle_inputs[1] != inputs:
            emitters = effective_emitters(self.scene, s)
            key = tuple(emitters)
            if key != self._particle_key:
                self._particle_system = ParticleSystem(emitters)
                self._particle_key = key
            self._particle_inputs = (self.scene, inputs)
        return self._particle_system

    # -- the frame --------------------------------------------------------------------------
    def resolved_settings(self) -> Settings:
        """``settings`` with every ``auto`` resolved for this GPU: what the passes run
        (cached while the settings object and its edit count stay the same)."""
        s = self.settings
        held, version, resolved, _ = self._resolved
        if held is not s or version != s.version:
            resolved, origins = resolve(s, self.resolution)
            self._resolved = (s, s.version, resolved, origins)
        return resolved

    def auto_choices(self) -> dict:
        """{key: (value, origin)} of the keys that are auto now ("profile", "kind" or "reference")."""
        self.resolved_settings()
        return dict(self._resolved[3])

    def render(self, time: float | None = None) -> Frame:
        """One frame. Its simulate step writes the particles on the GPU; ``frame.particles`` is
        their numpy reference, evaluated only if a consumer asks (app/particles/lazy.py), into
        the particle system's own arrays: valid until the next render (copy them to keep them)."""
        s = self.resolved_settings()
        t = s["render.time"] if time is None else float(time)
        size = tuple(s["render.size"])
        self.timers.begin_frame()
        t0 = _time.perf_counter()
        forget_applied(self.ctx)  # GL state may have been set outside psmlab since the last frame
        forget_block_bindings(self.ctx)
        system = self.particle_system()
        particles = LazyParticles(system, t)
        light = light_direction(self.scene, s)
        frame = Frame(self.ctx, s, self.scene, t, size, self.camera.state(size), light, particles, self.timers,
                      self.frame_index, light_basis=self.light_basis.update(light))
        frame["scene.mesh"] = self._scene_mesh()
        frame["particles.count"] = system.count
        frame["particle_shadow"] = OFF_BINDING
        frame["ao"] = self._white
        self.cpu_inputs_ms = (_time.perf_counter() - t0) * 1e3
        with self.timers.scope("simulate"):  # the particles of this frame, on the GPU
            frame["particles.buffer"] = self.simulation.run(system, t)
        if self.debug:
            self._check_gl("before the frame")
        ran = []
        for p in self.passes:
            if not p.needed(frame):
                continue
            before = set(frame.resources) if self.debug else None
            p.state.apply(self.ctx)
            self._execute(p, frame)
            ran.append(p.name)
            if self.debug:
                self._check_gl(f"pass '{p.name}'")
                undeclared = set(frame.resources) - before - set(p.writes)
                if undeclared:
                    raise PipelineError(f"pass '{p.name}' wrote {', '.join(sorted(undeclared))}, "
                                        f"which it does not declare in its writes")
        frame.stats["passes_run"] = ran
        frame.stats["particles.cpu_evaluated"] = particles.evaluated  # did a pass ask for numpy particles
        NEUTRAL.apply(self.ctx)
        self._park_framebuffer()
        self.timers.end_frame()
        self.frame_index += 1
        self.last_frame = frame
        return frame

    def _execute(self, p, frame: Frame):
        """Run pass ``p``; where the GPU could not make its objects (an incomplete framebuffer,
        GL_OUT_OF_MEMORY), a GpuError names the settings that size them. The objects it did make
        stay, with their keys, so the same settings are refused again without running the pass
        (it would draw into them); any change of settings lets it try again."""
        refused = self._refused and self._refused.get(p.name)  # (no call on the path of every frame)
        if refused:
            if refused[0] == _allocation_key(frame.settings):
                raise GpuError(refused[1])
            del self._refused[p.name]
        made = Resources.made
        try:
            if p.times_own_steps:
                p.execute(frame)
            else:
                with self.timers.scope(p.name):
                    p.execute(frame)
        except moderngl.Error as exc:  # moderngl raises where a framebuffer is incomplete
            if "framebuffer is not complete" not in str(exc):
                raise
            self.ctx.error  # read: the refused attachment's GL_OUT_OF_MEMORY is this refusal's too
            self._refuse(p, frame, str(exc))
        if Resources.made != made and self.ctx.error == "GL_OUT_OF_MEMORY":
            self._refuse(p, frame, "GL_OUT_OF_MEMORY: the driver is out of memory")

    def _refuse(self, p, frame: Frame, why: str):
        s = frame.settings
        named = ", ".join(f"{k}={_setting_text(s[k])}" for k in p.sized_by)
        message = f"{named}: pass '{p.name}' could not make its GPU objects ({why}); lower {' or '.join(p.sized_by)}"
        self._refused[p.name] = (_allocation_key(s), message)
        raise GpuError(message)

    def _park_framebuffer(self):
        """Bind framebuffer 0 (the window's, or none headless). moderngl rebinds a dead name
        if a framebuffer is released while bound, so nothing of ours stays bound between frames."""
        if self._fb0 is None:
            self._fb0 = self.ctx.detect_framebuffer(0)
        self._fb0.use()

    def _check_gl(self, where: str):
        err = self.ctx.error
        if err != "GL_NO_ERROR":
            raise RuntimeError(f"OpenGL error {err} after {where}")

    # -- outputs ----------------------------------------------------------------------------
    def read_color(self) -> np.ndarray:
        """(H, W, 4) uint8 of the last frame, top row first."""
        tex = self.last_frame["color"]
        w, h = tex.size
        img = np.frombuffer(tex.read(), np.uint8).reshape(h, w, 4)
        return img[::-1].copy()

    def timings(self, window: int = 60) -> list[dict]:
        """Per scope: last, rolling mean, min, max GPU ms over ``window`` frames; passes with steps
        also get a total row (the sum of their steps' means)."""
        return [{"pass": name, **summary} for name, summary in self.timers.table(window, since=self.timers.frame - 8)]

    def release(self):
        self._park_framebuffer()
        for p in self.passes:
            p.release()
        self.passes = []
        self.simulation.release()
        self.shaders.release()
        self.timers.release()
        for obj in (self._mesh, self._white):
            if obj is not None:
                obj.release()
        self._mesh = None
