"""Camera and light matrices. The only module that uses pyrr; everything it returns is float32.

Convention: pyrr's row-vector layout, ``clip = p @ view @ proj`` for a row vector p. Its bytes
are exactly GLSL's column-major ``mat4`` for ``proj * view * p``, so ``m.tobytes()`` goes to a
uniform as it is. Compose with ``@`` in the order the transforms apply (never pyrr's
``Matrix44 *``, which multiplies in reverse order).
"""
from __future__ import annotations

import math

import numpy as np
from pyrr import matrix44

F4 = np.float32


def f32(m) -> np.ndarray:
    # "+ 0" turns -0.0 into +0.0, so equal matrices have equal bytes.
    return np.ascontiguousarray(np.asarray(m, dtype=F4) + F4(0))


def normalize(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError(f"cannot normalize {v!r}")
    return v / n


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    return f32(matrix44.create_perspective_projection(fov_y_deg, aspect, near, far, dtype=np.float64))


def orthographic(left, right, bottom, top, near, far) -> np.ndarray:
    return f32(matrix44.create_orthogonal_projection(left, right, bottom, top, near, far, dtype=np.float64))


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    eye = np.asarray(eye, np.float64)
    target = np.asarray(target, np.float64)
    forward = normalize(target - eye)
    up = stable_up(forward, up)
    return f32(matrix44.create_look_at(eye, target, up, dtype=np.float64))


def stable_up(forward, preferred=(0.0, 1.0, 0.0)) -> np.ndarray:
    """``preferred`` unless it is (nearly) parallel to ``forward``; then the least aligned axis."""
    forward = normalize(forward)
    up = np.asarray(preferred, np.float64)
    if abs(float(np.dot(forward, normalize(up)))) > 0.999:
        up = np.eye(3)[int(np.argmin(np.abs(forward)))]
    return up


def light_basis(direction) -> np.ndarray:
    """Orthonormal rows (right, up, forward) with forward = the direction light travels.

    The basis turns continuously with the light: it is the basis of straight down
    (right = +X, up = +Z, forward = -Y) carried by the shortest rotation that takes -Y to
    ``forward``. A basis of every direction cannot be continuous on the whole sphere (hairy
    ball theorem); this one's only discontinuity is at straight UP (light travelling upward,
    from a sun at elevation -90 degrees, below every scene's ground), the point farthest from
    the lights scenes use, which all come from above. There the basis is defined as its limit
    when the light comes up the +X side: right = -X, up = +Z. Near it the basis turns fast
    about the light (by the azimuth, twice), nowhere else. It depends on the direction alone,
    not on the previous frame's basis, so a frame renders the same whatever came before it
    (captures and benches are reproducible).

    Valid for every non-zero direction, straight down and up and along any axis included.
    """
    forward = normalize(direction)
    x, y, z = (float(c) for c in forward)
    across = x * x + z * z  # = (1 - y)(1 + y)
    if across <= 1e-300:
        right = np.array([1.0, 0.0, 0.0]) if y < 0 else np.array([-1.0, 0.0, 0.0])
    else:
        # Rodrigues' rotation of +X about (-Y) x forward = (-z, 0, x): 1 - cos = 1 - y; the
        # second form keeps its digits near straight up, where 1 - y cancels.
        h = 1.0 / (1.0 - y) if y < 0 else (1.0 + y) / across
        right = np.array([1.0 - x * x * h, x, -x * z * h])
    right = normalize(right - float(np.dot(right, forward)) * forward)  # orthogonal to the last bit
    up = np.cross(forward, right)
    return np.stack([right, up, forward])


def view_from_basis(basis: np.ndarray, origin) -> np.ndarray:
    """World -> light view (row-vector layout): x along right, y along up, -z along forward.

    Matches look_at's right-handed view space, so the same orthographic projections apply.
    """
    r, u, f = np.asarray(basis, np.float64)
    o = np.asarray(origin, np.float64)
    m = np.eye(4)
    m[:3, 0] = r
    m[:3, 1] = u
    m[:3, 2] = -f
    m[3, 0] = -np.dot(r, o)
    m[3, 1] = -np.dot(u, o)
    m[3, 2] = np.dot(f, o)
    return f32(m)


def transform_points(points, m) -> np.ndarray:
    """Row-vector points (N,3) through m (4,4) with the perspective divide."""
    p = np.asarray(points, np.float64)
    h = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ np.asarray(m, np.float64)
    return h[:, :3] / h[:, 3:4]


def orbit_eye(target, distance, yaw_deg, pitch_deg) -> np.ndarray:
    """Camera position orbiting ``target`` (yaw about +Y, pitch above the horizon)."""
    yaw, pitch = math.radians(yaw_deg), math.radians(pitch_deg)
    offset = np.array([math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw)])
    return np.asarray(target, np.float64) + distance * offset


def spherical_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Direction light travels for a sun at (azimuth, elevation above the horizon)."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    to_sun = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    return -to_sun


def direction_angles(direction) -> tuple[float, float]:
    """Inverse of spherical_direction: (azimuth, elevation) in degrees."""
    to_sun = -normalize(direction)
    el = math.degrees(math.asin(max(-1.0, min(1.0, float(to_sun[1])))))
    az = math.degrees(math.atan2(float(to_sun[0]), float(to_sun[2])))
    return az, el


__all__ = [
    "f32", "normalize", "perspective", "orthographic", "look_at", "stable_up", "light_basis",
    "view_from_basis", "transform_points", "orbit_eye", "spherical_direction", "direction_angles",
]
