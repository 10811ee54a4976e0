"""Float64 numpy models of the depth-function maps (psm.mode=fom and moments) for
tests/shadows/fom/ and tests/shadows/moments/, written from the papers' formulas, not from the
GLSL: each texel's channels summed over the particles, and the reconstruction at a depth; the
runner both test modules drive the pass with; and the GPU memory a technique's builds made and
still hold, counted from the GL objects (``BuildMemory``: what every technique's memory_bytes()
is held to, in tests/shadows/test_technique.py, test_planned_memory.py and the moments' tests)."""
from __future__ import annotations

import ctypes

import moderngl
import numpy as np
import pytest

from app import SCENE_DIR
from app.reference.transmittance import reference_transmittance
from app.scene import light_direction, load_scene, particles_at, scene_settings
from app.shadows.sampling import sample_points
from gl_objects import SCAN_MARGIN, GlObjectCounter, gl_loader
from shadow_frames import PsmRunner

TAU_MAX_LOCAL = 16.0  # one particle's cap (app/shadows/depth_map.py)


@pytest.fixture(params=("raster", "binned"))
def runner(ctx, shaders, request):
    """(Imported by the test modules that use it.) The particle-shadow pass on hand-made particles,
    once per psm.map_accumulate path: every test of the maps holds for the raster splat and for
    the binned compute sums (run_map sets the path unless a test names one)."""
    r = PsmRunner(ctx, shaders)
    r.map_accumulate = request.param
    yield r
    r.release()


@pytest.fixture
def path_runner(ctx, shaders):
    """The same pass once, for tests that name psm.map_accumulate themselves."""
    r = PsmRunner(ctx, shaders)
    yield r
    r.release()


def run_map(runner, mode, particles, light, **kw):
    """One frame of psm.mode=``mode`` at a 32² map (unless ``kw`` says), and its channels read back."""
    kw = {"psm__mode": mode, f"{mode}__resolution": 32,
          "psm__map_accumulate": getattr(runner, "map_accumulate", "raster"), **kw}
    frame = runner.run(particles, light_dir=light, **kw)
    return frame, runner.pass_.technique.map.read_channels()


def texel_taus(particles, volume, resolution):
    """(res, res, N) optical depth of each particle at each texel centre, and (N,) its depth."""
    uvw = volume.to_volume(particles.position)
    c = (np.arange(resolution) + 0.5) / resolution
    du = (c[None, :, None] - uvw[None, None, :, 0]) * volume.extent[0]
    dv = (c[:, None, None] - uvw[None, None, :, 1]) * volume.extent[1]
    q = (du * du + dv * dv) / particles.radius.astype(np.float64) ** 2
    k = np.clip(1.0 - q, 0.0, None)
    opacity = particles.alpha.astype(np.float64) * k * k
    with np.errstate(divide="ignore"):
        tau = np.minimum(-np.log1p(-opacity), TAU_MAX_LOCAL)
    return tau, np.clip(uvw[:, 2], 0.0, 1.0)


def fom_channels(tau, depth, terms, margin):
    z = margin + depth * (1 - 2 * margin)
    out = [tau.sum(-1)]
    for k in range(1, terms + 1):
        out += [(tau * np.cos(2 * np.pi * k * z)).sum(-1), (tau * np.sin(2 * np.pi * k * z)).sum(-1)]
    return np.stack(out)


def fom_tau(ch, d, terms, margin, sigma):
    """Optical depth in front of depth d in [0, 1]: the integral of the windowed series."""
    x = margin + d * (1 - 2 * margin)
    tau = ch[0] * x
    for k in range(1, terms + 1):
        w = 2 * np.pi * k
        tau = tau + sigma[k - 1] * (2 * ch[2 * k - 1] * np.sin(w * x) + 2 * ch[2 * k] * (1 - np.cos(w * x))) / w
    return np.clip(tau, 0.0, np.maximum(ch[0], 0.0))


def power_channels(tau, depth, count=4):
    """Peters et al. 2016's power moments of the optical depth over z = 2 depth - 1 in [-1, 1]:
    b_j = sum_i tau_i z_i^j, j = 0..count (count 4 or 8), the map's channel order."""
    z = 2 * depth - 1
    return np.stack([(tau * z ** j).sum(-1) for j in range(count + 1)])


def moments_channels(tau, depth):
    return power_channels(tau, depth, 4)


# Muenstermann et al. 2018's wrapping zone: the depths map to angles phi = s (2 depth - 1) with
# s = pi - g / 2, g = 0.1 pi (the angle left empty around phi = +-pi, where the circle's
# depths would wrap), as app/shadows/moments/technique.py's MOMENTS_PHASE_SCALE declares for the GLSL.
TRIG_PHASE_SCALE = np.pi - 0.5 * (0.1 * np.pi)


def trig_channels(tau, depth, count=4, scale=TRIG_PHASE_SCALE):
    """The trigonometric moments (Peters et al. 2016; MBOIT) of the optical depth over the phase
    phi = scale (2 depth - 1): b_0 = sum_i tau_i, then Re and Im of c_k = sum_i tau_i exp(i k phi_i)
    for k = 1..count / 2 (count real values), the map's channel order: cos phi, sin phi, cos 2 phi, ..."""
    phi = scale * (2 * depth - 1)
    out = [tau.sum(-1)]
    for k in range(1, count // 2 + 1):
        out += [(tau * np.cos(k * phi)).sum(-1), (tau * np.sin(k * phi)).sum(-1)]
    return np.stack(out)


def model_channels(tau, depth, basis, count):
    """(count + 1, ...) a texel's channels, tau (..., N) and depth (N,) or broadcasting with it."""
    return power_channels(tau, depth, count) if basis == "power" else trig_channels(tau, depth, count)


def layers_transmittance(tau, depth, d):
    """The exact T at depth d behind optical depths tau_i at depths depth_i: exp(-sum tau_i [depth_i < d]).
    What every moment bound gives (both bounds, as the bias goes to 0) when a ray holds at most
    count / 2 distinct depths: the moment matrix (Hankel or Toeplitz, (count / 2 + 1)^2) is then
    singular, the moment problem determinate, and the only distribution with those moments the
    layers themselves, so the receiver's own point gets no weight."""
    tau, depth = np.asarray(tau, np.float64), np.asarray(depth, np.float64)
    return float(np.exp(-tau[depth < d].sum()))


def moments_fraction(b, z, bias, overestimation):
    """Hamburger 4-moment bound (Muenstermann et al. 2018, eq. for 4 power moments): the
    fraction of the distribution with normalized moments b (4,) before z, by solving the 3x3
    Hankel system for the kernel polynomial and weighting its roots."""
    b = (1 - bias) * np.asarray(b, np.float64) + bias * np.array([0.0, 0.375, 0.0, 0.375])
    hankel = np.array([[1, b[0], b[1]], [b[0], b[1], b[2]], [b[1], b[2], b[3]]])
    c = np.linalg.solve(hankel, [1.0, z, z * z])
    disc = max(c[1] ** 2 / (4 * c[2] ** 2) - c[0] / c[2], 0.0)
    z1, z2 = -c[1] / (2 * c[2]) - np.sqrt(disc), -c[1] / (2 * c[2]) + np.sqrt(disc)
    # Weights of the support points (z, z1, z2) from the Vandermonde system on moments 0..2.
    vander = np.array([[1, 1, 1], [z, z1, z2], [z * z, z1 * z1, z2 * z2]])
    w = np.linalg.solve(vander, [1.0, b[0], b[1]])
    return overestimation * w[0] + w[1] * (z1 < z) + w[2] * (z2 < z)


def moments_transmittance(ch, d, bias, overestimation):
    b0 = max(ch[0], 0.0)
    if d >= 1.0 or b0 < 1e-7:
        return np.exp(-b0)
    f = moments_fraction(ch[1:] / b0, 2 * d - 1, bias, overestimation)
    return np.exp(-b0 * np.clip(f, 0.0, 1.0))


def texel_points(volume, resolution, texels, depths):
    """World points at the centres of ``texels`` [(i, j), ...] (row j, column i) at each depth."""
    uvw = [((i + 0.5) / resolution, (j + 0.5) / resolution, d) for i, j in texels for d in depths]
    return volume.to_world(np.array(uvw, np.float64))


def assert_sound(channels, t):
    """Finite map and samples, T in [0, 1]."""
    assert np.isfinite(channels).all(), "NaN or Inf in the map"
    assert np.isfinite(t).all(), "NaN or Inf in the transmittance"
    assert t.min() >= 0.0 and t.max() <= 1.0, (t.min(), t.max())


def ray_points(volume, uv, n=64):
    """n world points along the light ray through volume coordinates ``uv``, depth 0.5/n .. 1 - 0.5/n."""
    z = (np.arange(n) + 0.5) / n
    return volume.to_world(np.stack([np.full(n, uv[0]), np.full(n, uv[1]), z], axis=1)), z


def layers_leak(runner, **kw) -> float:
    """The light leaked on assets/scenes/layers.toml (far-apart layers): max(T - T_ref) over 3
    light rays of 96 points, with a 64² map (``kw``: the technique and its settings)."""
    scene = load_scene(SCENE_DIR / "layers.toml")
    s = scene_settings(scene)
    p = particles_at(scene, s)
    light = light_direction(scene, s)
    frame = runner.run(p, light_dir=light, **{"moments__resolution": 64, **kw})
    worst = 0.0
    for uv in ((0.5, 0.5), (0.4, 0.6), (0.6, 0.45)):
        pts, _ = ray_points(frame["psm.volume"], uv, 96)
        exact = reference_transmittance(p.position, p.radius, p.alpha, light, pts)
        worst = max(worst, float((sample_points(frame, pts) - exact).max()))
    return worst


_BYTES = {"f1": 1, "f2": 2, "f4": 4, "u1": 1, "u2": 2, "u4": 4, "i1": 1, "i2": 2, "i4": 4}
_MAKERS = ("buffer", "texture", "texture_array", "texture3d", "texture_cube", "depth_texture", "depth_texture_cube",
           "renderbuffer", "depth_renderbuffer")


class Allocations:
    """Bytes held by every texture, renderbuffer and buffer made through a moderngl Context while
    it is on and not released since, from each object's own size, components and dtype."""

    def __init__(self, monkeypatch):
        self.made = []
        self.on = True
        for name in _MAKERS:
            monkeypatch.setattr(moderngl.Context, name, self._recording(getattr(moderngl.Context, name)))

    def _recording(self, make):
        def wrapper(ctx, *args, **kwargs):
            obj = make(ctx, *args, **kwargs)
            if self.on:
                self.made.append(obj)
            return obj
        return wrapper

    @staticmethod
    def held(obj) -> int:
        if isinstance(obj.mglo, moderngl.InvalidObject):  # released
            return 0
        if isinstance(obj, moderngl.Buffer):
            return obj.size
        if isinstance(obj, moderngl.Texture3D):
            depth, texel = obj.depth, obj.components * _BYTES[obj.dtype]
        else:  # Texture.depth, Renderbuffer.depth: a depth format, 24-bit depth in 32
            depth = obj.layers if isinstance(obj, moderngl.TextureArray) else 6 if isinstance(obj, moderngl.TextureCube) else 1
            texel = 4 if getattr(obj, "depth", False) else obj.components * _BYTES[obj.dtype]
        return obj.width * obj.height * depth * texel * max(1, getattr(obj, "samples", 0))

    @property
    def bytes(self) -> int:
        return sum(self.held(obj) for obj in self.made)


# glGet*Parameteriv names (GL 4.5 core)
_TEX_W, _TEX_H, _TEX_D = 0x1000, 0x1001, 0x8071
_TEX_BITS = (0x805C, 0x805D, 0x805E, 0x805F, 0x884A, 0x88F1, 0x8C3F)  # red..alpha, depth, stencil, shared-exponent
_RB_W, _RB_H, _RB_SAMPLES = 0x8D42, 0x8D43, 0x8CAB
_RB_BITS = (0x8D50, 0x8D51, 0x8D52, 0x8D53, 0x8D54, 0x8D55)
_BUFFER_SIZE = 0x8764
_GET = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint, ctypes.POINTER(ctypes.c_int))
_GET_LEVEL = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_int, ctypes.c_uint, ctypes.POINTER(ctypes.c_int))
_HOLDING = ("texture", "renderbuffer", "buffer")


class DriverBytes:
    """What the GL driver says it holds for the objects made between ``start()`` and ``stop()``
    (any number of such spans) and alive now: each texture sized by the driver's own answers (every
    mip level's width x height x depth x the bits of its internal format), each renderbuffer
    likewise, each buffer by GL_BUFFER_SIZE. The objects are found by scanning the names
    (tests/gl_objects.py), not through moderngl: a texture made by any route counts."""

    def __init__(self, ctx):
        self.counter = GlObjectCounter(ctx)
        fn = gl_loader(ctx)
        self._tex = fn("glGetTextureLevelParameteriv", _GET_LEVEL)
        self._rb = fn("glGetNamedRenderbufferParameteriv", _GET)
        self._buf = fn("glGetNamedBufferParameteriv", _GET)
        self.names = {kind: set() for kind in _HOLDING}
        self._before = None

    def _live(self) -> dict[str, set[int]]:
        c = self.counter
        return {kind: {n for n in range(1, c._next_name(kind) + SCAN_MARGIN) if c._is[kind](n)} for kind in _HOLDING}

    def start(self):
        self._before = self._live()

    def stop(self):
        live = self._live()
        for kind in _HOLDING:
            self.names[kind] = (self.names[kind] & live[kind]) | (live[kind] - self._before[kind])

    def _ask(self, get, *args) -> int:
        v = ctypes.c_int(0)
        get(*args, ctypes.byref(v))
        return v.value

    def _texture_bytes(self, name: int) -> int:
        total = 0
        for level in range(16):
            w, h, d = (self._ask(self._tex, name, level, p) for p in (_TEX_W, _TEX_H, _TEX_D))
            if w == 0:
                break
            bits = sum(self._ask(self._tex, name, level, p) for p in _TEX_BITS)
            total += w * h * max(d, 1) * bits // 8
        return total

    def _renderbuffer_bytes(self, name: int) -> int:
        w, h, samples = (self._ask(self._rb, name, p) for p in (_RB_W, _RB_H, _RB_SAMPLES))
        return w * h * max(samples, 1) * sum(self._ask(self._rb, name, p) for p in _RB_BITS) // 8

    def bytes(self) -> int:
        live = self._live()
        names = {kind: self.names[kind] & live[kind] for kind in _HOLDING}
        return (sum(self._texture_bytes(n) for n in names["texture"])
                + sum(self._renderbuffer_bytes(n) for n in names["renderbuffer"])
                + sum(self._ask(self._buf, n, _BUFFER_SIZE) for n in names["buffer"]))


class BuildMemory:
    """The GPU memory a technique class's ``build`` calls made and that is still held, counted
    both ways (``Allocations``: moderngl objects; ``DriverBytes``: the driver's objects: a
    texture made past moderngl's makers, or sized otherwise than its object says, shows as a
    difference), while the test's monkeypatch stands. What the technique makes in ``__init__``
    (its parameter blocks, a few dozen bytes) is not counted, nor is what the frame makes outside
    the technique's builds."""

    def __init__(self, ctx, cls, monkeypatch):
        self.allocations = Allocations(monkeypatch)
        self.allocations.on = False
        self.driver = DriverBytes(ctx)
        self.builds = 0
        build = cls.build

        def counted(tech, frame):
            self.driver.start()
            self.allocations.on = True
            try:
                return build(tech, frame)
            finally:
                self.allocations.on = False
                self.driver.stop()
                self.builds += 1

        monkeypatch.setattr(cls, "build", counted)

    def bytes(self) -> tuple[int, int]:
        """(moderngl-counted bytes, driver-counted bytes) held now."""
        return self.allocations.bytes, self.driver.bytes()
