"""The PSM's light-space volume, fitted every frame to the particles.

The volume is a box in the light's basis (app.math3d.light_basis: right, up, forward = the way
light travels). Each particle is a sphere of its radius for fitting: its light-facing disc,
projected on any axis, spans centre +- radius, so the fit along and across the light is
``min/max(centre . axis -+ radius)`` over particles. Nothing else (receivers, camera) is in
it: receivers beyond the far side read the far side's transmittance, which is exact there
because no particle lies beyond it.

Volume coordinates uvw are [0, 1]^3 inside; w = 0 is the side nearest the light, so a PSM slice
s covers w in [s / D, (s + 1) / D). ``world_to_volume`` is float32 4x4 in the row-vector layout
of app/math3d.py (``uvw1 = [x, y, z, 1] @ M``), byte-identical to GLSL's mat4 for ``M * p``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app import math3d

# A volume is never thinner than this, relative to its distance from the origin (float32
# keeps ~7 digits; a thinner box would quantize uvw) nor than MIN_EXTENT absolutely.
MIN_EXTENT = 1e-4
RELATIVE_MIN_EXTENT = 1e-5
# Zero particles: a unit cube at the origin (nothing reads it as shadow: the PSM is all 1).
EMPTY_HALF_EXTENT = 0.5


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


def fit_volume(position, radius, light_dir) -> PsmVolume:
    """Volume of particles at ``position`` (N,3) with ``radius`` (N,) for light ``light_dir``."""
    basis = math3d.light_basis(light_dir)
    position = np.asarray(position, np.float32).reshape(-1, 3)
    radius = np.abs(np.asarray(radius, np.float32).reshape(-1))
    if len(position) == 0:
        lo = np.full(3, -EMPTY_HALF_EXTENT)
        hi = np.full(3, EMPTY_HALF_EXTENT)
    else:
        # Per axis in float32 (8x faster than a float64 matmul at 1M particles), then widened
        # by the float32 rounding of the dot products so the fit stays conservative.
        lo, hi = np.empty(3), np.empty(3)
        x, y, z = position[:, 0], position[:, 1], position[:, 2]
        for i, b in enumerate(basis.astype(np.float32)):
            d = x * b[0] + y * b[1] + z * b[2]
            lo[i] = float((d - radius).min())
            hi[i] = float((d + radius).max())
        slack = 4 * np.finfo(np.float32).eps * (float(np.abs(position).max()) + float(radius.max()))
        lo -= slack
        hi += slack
    centre = (lo + hi) / 2
    floor = max(MIN_EXTENT, RELATIVE_MIN_EXTENT * float(np.abs(centre).max()))
    extent = np.maximum(hi - lo, floor)
    lo = centre - extent / 2
    return PsmVolume(_world_to_volume(basis, lo, extent), _volume_to_world(basis, lo, extent), basis, lo, extent)


def fit_particles(particles, light_dir) -> PsmVolume:
    """fit_volume for an app.scene.Particles."""
    return fit_volume(particles.position, particles.radius, light_dir)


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


def _volume_to_world(basis, lo, extent) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = basis * extent[:, None]  # row i: axis i scaled, in the row-vector layout
    m[3, :3] = lo @ basis
    return math3d.f32(m)
