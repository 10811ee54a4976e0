"""An independent form of the particles' closed form (app/particles/closed_form.py's docstring):
the hash in Python integers masked to 32 bits, the rest in float64, one particle at a time.
Only the plume's age fraction is taken in float32 as the docstring defines it
(fract(float32(t) * float32(1 / lifetime) + u)), since float64 would move particles that sit
at the wrap of their lifetime from one end of the plume to the other."""
from __future__ import annotations

import math

import numpy as np

MASK = 0xFFFFFFFF


def lowbias32(x: int) -> int:
    x &= MASK
    x ^= x >> 16
    x = (x * 0x7FEB352D) & MASK
    x ^= x >> 15
    x = (x * 0x846CA68B) & MASK
    x ^= x >> 16
    return x


def particle_hash(seed: int, index: int, stream: int) -> int:
    key = lowbias32(seed + lowbias32(stream + 0x9E3779B9))
    return lowbias32(index ^ key)


def uniform(seed, index, stream) -> float:
    return (particle_hash(seed, index, stream) >> 8) / 2.0 ** 24


def particle(e, index: int, t: float) -> tuple[np.ndarray, float]:
    """(position (3,) float64, alpha) of particle ``index`` of emitter ``e`` at time ``t``."""
    u = [uniform(e.seed, index, k) for k in range(10)]
    if e.shape == "box":
        unit = np.array([2 * u[0] - 1, 2 * u[1] - 1, 2 * u[2] - 1])
    else:
        c, phi, r = 2 * u[0] - 1, 2 * math.pi * u[1], u[2] ** (1 / 3)
        s = math.sqrt(max(1 - c * c, 0.0))
        unit = r * np.array([s * math.cos(phi), s * math.sin(phi), c])
    w = [0.2 + 0.6 * u[3 + k] for k in range(3)]
    ph = [2 * math.pi * u[6 + k] for k in range(3)]
    wave = e.motion * np.array([math.sin(w[0] * t + ph[0]), 0.5 * math.sin(w[1] * t + ph[1]), math.cos(w[2] * t + ph[2])])
    center, extent = np.array(e.center, np.float64), np.array(e.extent, np.float64)
    if e.kind == "drift":
        return center + unit * extent + wave, e.alpha
    x = np.float32(t) * np.float32(1 / e.lifetime) + np.float32(u[9])
    f = float(x - np.floor(x))
    age = f * e.lifetime
    angle = e.path_speed * (t - age)
    emitter = center + e.path_radius * np.array([math.cos(angle), 0.0, math.sin(angle)])
    return emitter + unit * (extent + e.spread * age) + np.array([0.0, e.rise_speed * age, 0.0]) + wave, e.alpha * (1 - f)


def particles(emitters, t: float, limit: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indices into the system, positions (n, 3), alphas): the first ``limit`` particles of each emitter."""
    idx, pos, alpha = [], [], []
    first = 0
    for e in emitters:
        for i in range(min(e.count, limit)):
            p, a = particle(e, i, t)
            idx.append(first + i)
            pos.append(p)
            alpha.append(a)
        first += e.count
    return np.array(idx, np.int64), np.array(pos).reshape(-1, 3), np.array(alpha)
