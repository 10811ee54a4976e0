"""The PSM's light-space volume, fitted every frame to the particles.

The volume is a box in the frame's light basis (rows right, up, forward = the way light
travels; app.frame.Frame.light_basis, which turns continuously as the light moves). Each particle is the light-facing disc of its radius at its centre: across the
light it spans centre +- radius, so the fit there is ``min/max(centre . axis -+ radius)``; along
the light it has no thickness (both voxelizations put a particle in the one slice of its
centre's depth, shaders/shadows/raster_splat/splat.geom and shaders/shadows/psm/voxelize.comp),
so the fit there is ``min/max(centre . forward)``, and the first and last slices both hold
particles. Nothing else (receivers, camera) is in it: receivers beyond the far side read the
far side's transmittance, which is exact there because no particle lies beyond it.

Volume coordinates uvw are [0, 1]^3 inside; w = 0 is the side nearest the light, so a PSM slice
s covers w in [s / D, (s + 1) / D). ``world_to_volume`` is float32 4x4 in the row-vector layout
of app/math3d.py (``uvw1 = [x, y, z, 1] @ M``), byte-identical to GLSL's mat4 for ``M * p``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app import math3d
from app.scene import Particles

# A volume is never thinner than this, relative to its distance from the origin (float32
# keeps ~7 digits; a thinner box would quantize uvw) nor than MIN_EXTENT absolutely.
MIN_EXTENT = 1e-4
RELATIVE_MIN_EXTENT = 1e-5
# Zero particles: a unit cube at the origin (nothing reads it as shadow: the PSM is all 1).
EMPTY_HALF_EXTENT = 0.5
# Particles per block of the fit: the block's (3, 3, block) float32 products stay in cache.
FIT_BLOCK = 1 << 15
# Which light axes (right, up, forward) a particle's radius widens the fit on.
ACROSS_LIGHT = np.float32([1, 1, 0])


@dataclass(frozen=True)
class PsmVolume:
    world_to_volume: np.ndarray  # (4,4) f32, row-vector layout: world -> uvw
    volume_to_world: np.ndarray  # (4,4) f32, its inverse
    basis: np.ndarray  # (3,3) f64 rows: right, up, forward (light travel)
    lo: np.ndarray  # (3,) f64 light-space min (right, up, forward coordinates)
    extent: np.ndarray  # (3,) f64 world units along right, up, forward; all > 0

    def to_volume(self, points) -> np.ndarray:
        """(N,3) world -> (N,3) uvw, float64 (for tests and the reference's point sets)."""
        light = np.asarray(points, np.float64) @ self.basis.T
        return (light - self.lo) / self.extent

    def to_world(self, uvw) -> np.ndarray:
        light = self.lo + np.asarray(uvw, np.float64) * self.extent
        return light @ self.basis


_BASES: dict = {}  # light direction (float64 bytes) -> math3d.light_basis of it


def light_basis(light_dir) -> np.ndarray:
    """math3d.light_basis(light_dir), remembered for the last few directions: the light rarely
    changes between frames and the basis takes two np.cross (~0.1 ms)."""
    key = np.asarray(light_dir, np.float64).tobytes()
    basis = _BASES.get(key)
    if basis is None:
        if len(_BASES) >= 8:
            _BASES.clear()
        basis = _BASES[key] = math3d.light_basis(light_dir)
        basis.flags.writeable = False
    return basis.copy()


def fit_volume(position, radius, light_dir, basis=None) -> PsmVolume:
    """Volume of particles at ``position`` (N,3) with ``radius`` (N,) for light ``light_dir``
    (in ``basis``, as fit_particles)."""
    position = np.asarray(position, np.float32).reshape(-1, 3)
    radius = np.asarray(radius, np.float32).reshape(-1)
    return fit_particles(Particles(position, radius, alpha=None, color=None), light_dir, basis)


def fit_particles(particles, light_dir, basis=None) -> PsmVolume:
    """fit_volume for an app.scene.Particles (its per-axis positions and radius runs, reused)
    or anything with ``position`` and ``radius``. ``basis``: the frame's light basis (rows right,
    up, forward = light_dir; app.frame.Frame.light_basis); left out, light_basis(light_dir)."""
    if not isinstance(particles, Particles):
        return fit_volume(particles.position, particles.radius, light_dir, basis)
    basis = light_basis(light_dir) if basis is None else np.array(basis, np.float64)
    if particles.count == 0:
        lo = np.full(3, -EMPTY_HALF_EXTENT)
        hi = np.full(3, EMPTY_HALF_EXTENT)
    else:
        lo, hi = _light_extremes(particles, basis)
    centre = (lo + hi) / 2
    floor = max(MIN_EXTENT, RELATIVE_MIN_EXTENT * float(np.abs(centre).max()))
    extent = np.maximum(hi - lo, floor)
    lo = centre - extent / 2
    return PsmVolume(_world_to_volume(basis, lo, extent), volume_to_world(basis, lo, extent), basis, lo, extent)


def _light_extremes(particles, basis) -> tuple[np.ndarray, np.ndarray]:
    """min/max(centre . axis -+ radius) across the light (right, up) and min/max(centre .
    forward) along it, float64, widened by the float32 rounding of the dot products so the
    fit stays conservative.

    In float32, d = (x b0 + y b1) + z b2 for the three axes at once (8x faster than a float64
    matmul at 1M particles), by blocks that stay in cache. Over a run of one radius r,
    min(d - r) = min(d) - r exactly (rounding is monotonic), so with few runs the radius
    costs no pass over the particles.
    """
    axes = np.asarray(particles.position_axes(), np.float32)
    n = axes.shape[1]
    runs = particles.radius_runs()
    if runs is None:
        radius = np.abs(np.asarray(particles.radius, np.float32))
        r_max, abs_max = radius.max(), np.abs(axes).max()
    else:
        run_r = np.abs(np.array([run[2] for run in runs], np.float32))
        mins, maxs = particles.run_extremes()
        r_max = run_r.max()
        abs_max = np.max([np.abs(np.asarray(mins, np.float32)).max(), np.abs(np.asarray(maxs, np.float32)).max()])
    b = basis.astype(np.float32)[:, :, None]  # (light axis, coordinate, 1)
    size = min(n, FIT_BLOCK)
    products, d = np.empty((3, 3, size), np.float32), np.empty((3, size), np.float32)
    lows, highs = [], []  # per block, (3,) float32
    for start in range(0, n, FIT_BLOCK):
        stop = min(start + FIT_BLOCK, n)
        p = np.multiply(b, axes[None, :, start:stop], out=products[:, :, : stop - start])
        dd = np.add(p[:, 0], p[:, 1], out=d[:, : stop - start])
        dd += p[:, 2]
        if runs is None:
            r = radius[start:stop]
            low, high = np.subtract(dd, r, out=p[:, 0]).min(axis=1), np.add(dd, r, out=p[:, 1]).max(axis=1)
            low[2], high[2] = dd[2].min(), dd[2].max()  # along the light: the centres
        else:
            inside = [(max(a, start) - start, r) for (a, b_, _), r in zip(runs, run_r) if a < stop and b_ > start]
            cuts = [c for c, _ in inside]
            r = np.array([r for _, r in inside], np.float32) * ACROSS_LIGHT[:, None]
            low = (np.minimum.reduceat(dd, cuts, axis=1) - r).min(axis=1)
            high = (np.maximum.reduceat(dd, cuts, axis=1) + r).max(axis=1)
        lows.append(low)
        highs.append(high)
    lo = np.min(lows, axis=0).astype(np.float64)
    hi = np.max(highs, axis=0).astype(np.float64)
    # As float(max |position|) + float(max radius), NaN included.
    slack = 4 * np.finfo(np.float32).eps * (float(abs_max) + float(r_max))
    return lo - slack, hi + slack


def _world_to_volume(basis, lo, extent) -> np.ndarray:
    # view_from_basis puts the world origin of the light view at the volume centre's world
    # position, so the float32 matrix's translation stays small; its z axis is -forward.
    centre_light = lo + extent / 2
    centre_world = centre_light @ basis
    view = np.asarray(math3d.view_from_basis(basis, centre_world), np.float64)
    # view space (x, y, z) = (right, up, -forward) relative to the centre -> uvw.
    to_uvw = np.eye(4)
    to_uvw[0, 0] = 1.0 / extent[0]
    to_uvw[1, 1] = 1.0 / extent[1]
    to_uvw[2, 2] = -1.0 / extent[2]
    to_uvw[3, :3] = 0.5
    return math3d.f32(view @ to_uvw)


def volume_to_world(basis, lo, extent) -> np.ndarray:
    """uvw -> world (row-vector layout, float32) of the box at light-space ``lo`` with ``extent``."""
    m = np.eye(4)
    m[:3, :3] = basis * extent[:, None]  # row i: axis i scaled, in the row-vector layout
    m[3, :3] = lo @ basis
    return math3d.f32(m)
