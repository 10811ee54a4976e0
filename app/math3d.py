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
    """Orthonormal rows (right, up, forward) with forward = the direction light travels: the
    basis of one light on its own (right horizontal), what the first frame of a sequence uses.

    Valid for every non-zero direction, straight down and along any axis included. Not
    continuous: near vertical it switches its up vector (at |cos| = 0.999), and no basis of
    each direction alone can be continuous on the whole sphere (hairy ball theorem); frames
    of a moving light take theirs from LightBasis, which turns with the light.
    """
    forward = normalize(direction)
    up = stable_up(forward)
    right = normalize(np.cross(up, forward))
    up = np.cross(forward, right)
    return np.stack([right, up, forward])


def transport_basis(basis, direction) -> np.ndarray:
    """``basis`` (rows right, up, forward) turned by the shortest rotation that takes its
    forward to ``direction``: the grid turns exactly as far as the light and never about it.
    Light reversed in one step (no shortest rotation): light_basis(direction)."""
    basis = np.asarray(basis, np.float64)
    forward = normalize(direction)
    if np.array_equal(forward, basis[2]):
        return basis.copy()
    (rx, ry, rz), (px, py, pz) = basis[0].tolist(), basis[2].tolist()
    fx, fy, fz = forward.tolist()
    c = px * fx + py * fy + pz * fz
    if c <= -1.0 + 1e-12:
        return light_basis(forward)
    # Rodrigues: right + v x right + v x (v x right) / (1 + c), v = p x f (axis times sine).
    vx, vy, vz = py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx
    wx, wy, wz = vy * rz - vz * ry, vz * rx - vx * rz, vx * ry - vy * rx
    k = 1.0 / (1.0 + c)
    rx, ry, rz = (rx + wx + k * (vy * wz - vz * wy), ry + wy + k * (vz * wx - vx * wz),
                  rz + wz + k * (vx * wy - vy * wx))
    d = rx * fx + ry * fy + rz * fz  # orthonormal to the last bit
    right = normalize((rx - d * fx, ry - d * fy, rz - d * fz))
    rx, ry, rz = right.tolist()
    up = (fy * rz - fz * ry, fz * rx - fx * rz, fx * ry - fy * rx)
    return np.array([(rx, ry, rz), up, (fx, fy, fz)])


class LightBasis:
    """The light basis of a sequence of frames (one per renderer): the first frame's is
    light_basis(direction); each later one is the previous one transported to the new
    direction (transport_basis), so the shadow grid turns continuously with the light
    everywhere on the sphere, through straight down and up alike, and a light that does not
    move keeps its basis bit for bit.

    Why from the previous frame and not a function of the direction alone: such a basis,
    if continuous, has a singular point somewhere (hairy ball theorem) and turns about the
    light by the azimuth around every circle of lights, so it cannot keep the grid square to
    the horizontal the way light_basis does. Square is what suits clouds spread along the
    ground: on the default scene the shortest rotation from straight down (continuous
    everywhere but at straight up) fits a box of 7% more area across the light, and
    `psmlab accuracy --suite psm` measured its receivers' RMSE at 0.0069 instead of 0.0040
    (64^3 rgba8) and 0.0009 instead of 0.0008 (256^3). The price of the choice: the basis
    depends on the path the light took; after a closed loop the grid is turned about the
    light by the solid angle the loop encloses. A fresh renderer (capture, bench, accuracy),
    and a renderer given a new scene, start from light_basis, so their frames depend on the
    settings alone.
    """

    def __init__(self):
        self.basis: np.ndarray | None = None

    def update(self, direction) -> np.ndarray:
        """This frame's basis for light ``direction`` (a copy: the caller may keep or change it)."""
        self.basis = light_basis(direction) if self.basis is None else transport_basis(self.basis, direction)
        self.basis.flags.writeable = False
        return self.basis.copy()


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
    "f32", "normalize", "perspective", "orthographic", "look_at", "stable_up", "light_basis", "transport_basis", "LightBasis",
    "view_from_basis", "transform_points", "orbit_eye", "spherical_direction", "direction_angles",
]
