"""The particles' closed form of (emitter seed, particle index, time): the numpy reference of
shaders/particles/closed_form.glsl, which the GPU simulation (app/particles/simulate.py) runs.

Every per-particle constant comes from an integer hash of (seed, index within the emitter,
stream) in uint32 arithmetic (lowbias32, Chris Wellons' hash-prospector constants), so numpy and
GLSL get the same bits; a hash becomes a float as float(h >> 8) * 2^-24, exact in float32, so
both sides get the same uniform numbers in [0, 1). What follows is float32 arithmetic in the
same order on both sides; only sin, cos and the cube root differ by an ulp or two between numpy
and a GPU, hence "within float tolerance" for positions and "bit-identical" for the hash.

Two kinds of emitter:

- drift: p0 uniform in the emitter's ellipsoid (uniform cos(theta), phi, cube-root radius: no
  normal distribution needed) or box, then p0 + motion * (sin(w.x t + f.x), 0.5 sin(w.y t + f.y),
  cos(w.z t + f.z)) with w in [0.2, 0.8) rad/s and f in [0, 2 pi).
- plume: each particle's age fraction f = fract(t / lifetime + u) (its phase-shifted time modulo
  the lifetime); it was born at the emitter's position at t - age (a circle of path_radius
  around the centre, path_speed rad/s), rises at rise_speed and its puff grows by spread per
  second of age: p = E(t - age) + unit * (extent + spread * age) + (0, rise_speed * age, 0),
  plus the drift wobble; its alpha fades as alpha * (1 - f).
"""
from __future__ import annotations

import numpy as np

from app.gpu.interface import GlslConstants

# lowbias32's multipliers and the golden-ratio salt, as int32 bit patterns: a GLSL int literal
# cannot exceed 2^31 - 1, so closed_form.glsl reads them as uint(...) of these.
HASH_M1 = 0x7FEB352D
HASH_M2 = 0x846CA68B
HASH_SALT = 0x9E3779B9
# Hash streams: one independent uniform number per (particle, stream).
STREAM_SPAWN = 0  # 0, 1, 2: the spawn point's three numbers
STREAM_FREQ = 3   # 3, 4, 5: w.x, w.y, w.z
STREAM_PHASE = 6  # 6, 7, 8: f.x, f.y, f.z
STREAM_BIRTH = 9  # the plume's phase within the lifetime
SHAPES = ("sphere", "box")
KINDS = ("drift", "plume")
FREQ_MIN, FREQ_SPAN = 0.2, 0.6  # w in [0.2, 0.8) rad/s


def _int32_bits(v: int) -> int:
    return v - (1 << 32) if v >= 1 << 31 else v


CONSTANTS = GlslConstants("particles/closed_form.glsl", {
    "PCF_HASH_M1": _int32_bits(HASH_M1), "PCF_HASH_M2": _int32_bits(HASH_M2), "PCF_HASH_SALT": _int32_bits(HASH_SALT),
    "PCF_STREAM_SPAWN": STREAM_SPAWN, "PCF_STREAM_FREQ": STREAM_FREQ, "PCF_STREAM_PHASE": STREAM_PHASE,
    "PCF_STREAM_BIRTH": STREAM_BIRTH,
    "PCF_SHAPE_SPHERE": SHAPES.index("sphere"), "PCF_SHAPE_BOX": SHAPES.index("box"),
    "PCF_KIND_DRIFT": KINDS.index("drift"), "PCF_KIND_PLUME": KINDS.index("plume"),
    "PCF_FREQ_MIN": FREQ_MIN, "PCF_FREQ_SPAN": FREQ_SPAN, "PCF_TWO_PI": float(np.float32(2.0 * np.pi)),
}, doc="app/particles/closed_form.py")

_F = np.float32
TWO_PI = _F(CONSTANTS["PCF_TWO_PI"])  # float32(2 pi), the same float in GLSL


def lowbias32(x) -> np.ndarray:
    """lowbias32 of uint32 ``x`` (array), wrapping as uint32 does in GLSL."""
    x = np.array(x, dtype=np.uint32, copy=True)
    x ^= x >> np.uint32(16)
    x *= np.uint32(HASH_M1)
    x ^= x >> np.uint32(15)
    x *= np.uint32(HASH_M2)
    x ^= x >> np.uint32(16)
    return x


def particle_hash(seed: int, index, stream: int) -> np.ndarray:
    """uint32 hash of (emitter seed, particle indices within the emitter, stream)."""
    s = np.array([stream], np.uint32) + np.uint32(HASH_SALT)
    key = lowbias32(np.array([seed], np.uint32) + lowbias32(s))
    return lowbias32(np.asarray(index, np.uint32) ^ key)


def unit_float(h) -> np.ndarray:
    """float32 in [0, 1) from uint32 hashes: the top 24 bits, exactly."""
    return (np.asarray(h, np.uint32) >> np.uint32(8)).astype(np.float32) * _F(2.0 ** -24)


def uniforms(seed: int, count: int, first_stream: int, n: int) -> np.ndarray:
    """(n, count) float32: streams first_stream .. first_stream + n - 1 of particles 0..count-1."""
    index = np.arange(count, dtype=np.uint32)
    return np.stack([unit_float(particle_hash(seed, index, first_stream + k)) for k in range(n)]) \
        if count else np.zeros((n, 0), np.float32)


def unit_spawn(shape: str, u: np.ndarray) -> np.ndarray:
    """(3, N) float32 points of the unit ball (shape 'sphere') or cube ('box') from (3, N) uniforms."""
    if shape == "box":
        return u * _F(2.0) - _F(1.0)
    c = u[0] * _F(2.0) - _F(1.0)  # cos(theta), uniform: area-uniform directions
    s = np.sqrt(np.maximum(_F(1.0) - c * c, _F(0.0)))
    phi = u[1] * TWO_PI
    r = np.cbrt(u[2])  # volume-uniform radius
    return np.stack([r * (s * np.cos(phi)), r * (s * np.sin(phi)), r * c])


def emitter_constants(e) -> dict:
    """The per-particle constants of emitter ``e`` (an app.scene.Emitter): (3, N) float32 unit
    spawn points, frequencies and phases, and (N,) birth phases (a plume's; None for a drift)."""
    spawn = unit_spawn(e.shape, uniforms(e.seed, e.count, STREAM_SPAWN, 3))
    freq = _F(FREQ_MIN) + uniforms(e.seed, e.count, STREAM_FREQ, 3) * _F(FREQ_SPAN)
    phase = uniforms(e.seed, e.count, STREAM_PHASE, 3) * TWO_PI
    return {"spawn": spawn, "freq": freq, "phase": phase, "birth": uniforms(e.seed, e.count, STREAM_BIRTH, 1)[0] if e.kind == "plume" else None}


def drift_wave(freq, phase, t, motion, out=None) -> np.ndarray:
    """(3, N) float32 motion * (sin(w.x t + f.x), 0.5 sin(w.y t + f.y), cos(w.z t + f.z)), in
    place in ``out`` (3, N) if given (a renderer's scratch block: no allocation per frame)."""
    w = np.multiply(freq, _F(t), out=out)
    w += phase
    np.sin(w[:2], out=w[:2])
    np.cos(w[2], out=w[2])
    w[1] *= _F(0.5)
    w *= motion if np.ndim(motion) else _F(motion)
    return w


def drift_base(e, spawn) -> np.ndarray:
    """(3, N) float32 p0 = centre + unit * extent of a drift emitter."""
    return np.asarray(e.center, np.float32)[:, None] + spawn * np.asarray(e.extent, np.float32)[:, None]


def plume_age_fraction(e, birth, t) -> np.ndarray:
    """(N,) float32 age / lifetime in [0, 1): fract(t * (1 / lifetime) + birth phase)."""
    x = _F(t) * _F(1.0 / e.lifetime) + birth
    return x - np.floor(x)


def plume_base(e, spawn, birth, t) -> tuple[np.ndarray, np.ndarray]:
    """((3, N) position without the wobble, (N,) alpha) of a plume emitter at time t."""
    f = plume_age_fraction(e, birth, t)
    age = f * _F(e.lifetime)
    angle = _F(e.path_speed) * (_F(t) - age)  # where the emitter was at the particle's birth
    r = _F(e.path_radius)
    center = np.asarray(e.center, np.float32)[:, None]
    emitter = center + np.stack([r * np.cos(angle), np.zeros_like(angle), r * np.sin(angle)])
    size = np.asarray(e.extent, np.float32)[:, None] + _F(e.spread) * age
    rise = np.stack([np.zeros_like(age), _F(e.rise_speed) * age, np.zeros_like(age)])
    return emitter + spawn * size + rise, _F(e.alpha) * (_F(1.0) - f)


# Relative slack of emitter_bounds over float32 rounding of the closed form (a few ulps of the
# largest coordinate), so the bound holds for the GPU's sin/cos as well as numpy's.
BOUND_SLACK = 1e-5


def emitter_bounds(e) -> tuple[np.ndarray, np.ndarray] | None:
    """World (min, max) float64 that every particle's sphere of emitter ``e`` stays inside at
    every time, from the emitter's constants alone (no per-particle work): the unit spawn point
    lies in [-1, 1]^3 for both shapes, the wobble in +-motion * (1, 0.5, 1), a plume's puff grows
    to extent + spread * lifetime, rises by up to rise_speed * lifetime and is born on the
    emitter's circle of path_radius. None for an emitter without particles."""
    if e.count == 0:
        return None
    plume = e.kind == "plume"
    rise, spread, path = (e.rise_speed, e.spread, e.path_radius) if plume else (0.0, 0.0, 0.0)
    wobble = e.motion * np.array([1.0, 0.5, 1.0]) + e.radius + np.array([path, 0.0, path])
    center, extent = np.asarray(e.center, np.float64), np.asarray(e.extent, np.float64)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for age in (0.0, e.lifetime) if plume else (0.0,):  # linear in age: extremes at its ends
        mid = center + np.array([0.0, rise * age, 0.0])
        reach = extent + spread * age + wobble
        lo, hi = np.minimum(lo, mid - reach), np.maximum(hi, mid + reach)
    slack = BOUND_SLACK * (1.0 + np.maximum(np.abs(lo), np.abs(hi)).max())
    return lo - slack, hi + slack


def emitters_bounds(emitters) -> tuple[np.ndarray, np.ndarray] | None:
    """The union of emitter_bounds over ``emitters``; None when none has particles."""
    boxes = [b for b in (emitter_bounds(e) for e in emitters) if b is not None]
    if not boxes:
        return None
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
