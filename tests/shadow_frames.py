"""Particle-shadow passes on hand-made particles, for tests/shadows/: a Frame with just what the
pass reads, particle sets, the PSM read back as transmittance per slice, and two fixtures."""
from __future__ import annotations

import numpy as np
import pytest

from app.frame import CameraState, Frame
from app.gpu.programs import ShaderLibrary
from app.gpu.timers import GpuTimers
from app.particles.bounds import ParticleBoundsPass
from app.scene import Particles
from app.profile import resolution_for, resolve
from app.settings import Settings
from app.shadows.passes import ParticleShadowPass

@pytest.fixture(autouse=True)
def park_framebuffer(gl_session):
    """(Imported by the test modules that use it.) moderngl 5.13 re-binds the last used
    framebuffer when it creates one; a renderer released by a test leaves a deleted one
    "bound", so bind framebuffer 0 after each test."""
    yield
    gl_session.detect_framebuffer(0).use()


@pytest.fixture
def shaders(ctx):
    lib = ShaderLibrary(ctx)
    yield lib
    lib.release()


LIGHT = np.array([-0.55, -1.0, -0.35]) / np.linalg.norm([-0.55, -1.0, -0.35])


class PsmRunner:
    """The particle-shadow pass alone (the technique psm.mode names) on hand-made particles."""

    def __init__(self, ctx, shaders):
        self.ctx = ctx
        self.pass_ = ParticleShadowPass(ctx, shaders)
        self.bounds = ParticleBoundsPass(ctx, shaders)  # writes particles.bounds, which the pass reads
        self.timers = GpuTimers(ctx, enabled=False)
        self.buffer = None

    def frame(self, particles: Particles, light_dir=LIGHT, **overrides) -> Frame:
        """A Frame with just what the pass reads; ``overrides``: psm__depth=... for psm.depth."""
        s = Settings({"psm.resolution": 64, "psm.depth": 64})
        s.update({k.replace("__", "."): v for k, v in overrides.items()})
        s = resolve(s, resolution_for(self.ctx))[0]  # as the renderer does: a pass never sees auto
        if self.buffer is not None:
            self.buffer.release()
        self.buffer = self.ctx.buffer(particles.gpu_records().tobytes() or b"\0" * 32)
        eye = np.zeros(3)
        cam = CameraState(np.eye(4, dtype=np.float32), np.eye(4, dtype=np.float32), eye, 0.1, 100.0, 50.0)
        light = np.asarray(light_dir, np.float64) / np.linalg.norm(light_dir)
        frame = Frame(self.ctx, s, None, 0.0, (64, 64), cam, light, particles, self.timers)
        frame["particles.buffer"] = self.buffer
        if self.bounds.needed(frame):
            self.bounds.execute(frame)
        return frame

    def run(self, particles: Particles, light_dir=LIGHT, **overrides) -> Frame:
        frame = self.frame(particles, light_dir, **overrides)
        s = frame.settings
        assert self.pass_.needed(frame) == (s["psm.mode"] != "off" and particles.count > 0)
        self.pass_.execute(frame)
        assert self.ctx.error == "GL_NO_ERROR"
        return frame

    def release(self):
        self.pass_.release()
        self.bounds.release()
        if self.buffer is not None:
            self.buffer.release()


def make_particles(position, radius=0.3, alpha=0.2) -> Particles:
    position = np.asarray(position, np.float32).reshape(-1, 3)
    n = len(position)
    return Particles(position, np.broadcast_to(np.float32(radius), (n,)).astype(np.float32),
                     np.broadcast_to(np.float32(alpha), (n,)).astype(np.float32), np.full((n, 3), 0.8, np.float32))


def cloud(n, seed=1, alpha=0.2, radius=0.3, centre=(0, 3, 0), spread=(2, 1, 2)):
    rng = np.random.default_rng(seed)
    return make_particles(rng.normal(size=(n, 3)) * spread + centre, radius, alpha)


def read_transmittance(frame, name="psm.texture") -> np.ndarray:
    """(D, res, res) float64 transmittance per slice s (layer s // 4, channel s % 4)."""
    tex = frame[name]
    d = frame.settings["psm.depth"]
    raw = tex.read()
    if tex.dtype == "f2":
        v = np.exp(-np.frombuffer(raw, np.float16).astype(np.float64))
    else:
        v = np.frombuffer(raw, np.uint8).astype(np.float64) / 255.0
    v = v.reshape(tex.layers, tex.height, tex.width, 4)[: d // 4]
    return v.transpose(0, 3, 1, 2).reshape(d, tex.height, tex.width)
