"""Camera/light matrices: bytes exactly as GLSL's column-major mat4 expects, float32 always."""
import math

import numpy as np
import pytest

from app import math3d


def test_view_matrix_bytes_match_glsl_column_major():
    view = math3d.look_at((0, 0, 5), (0, 0, 0))
    # GLSL mat4 columns: identity rotation, translation (0, 0, -5) in column 3.
    expected = np.array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -5, 1], np.float32)
    assert view.dtype == np.float32
    assert view.tobytes() == expected.tobytes()


def test_projection_matrix_bytes_match_glsl_column_major():
    proj = math3d.perspective(90.0, 1.0, 1.0, 3.0)
    # f = 1/tan(45deg) = 1; (f+n)/(n-f) = -2; 2fn/(n-f) = -3; column 2 carries w = -z.
    expected = np.array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -2, -1, 0, 0, -3, 0], np.float32)
    assert proj.tobytes() == expected.tobytes()


def test_composition_order_is_apply_order():
    view = math3d.look_at((3, 4, 5), (0, 1, 0))
    proj = math3d.perspective(50, 1.5, 0.1, 100)
    p = np.array([[0.5, 1.0, -0.25]])
    clip = np.concatenate([p, [[1.0]]], axis=1) @ view.astype(np.float64) @ proj.astype(np.float64)
    via = math3d.transform_points(p, view @ proj)
    assert np.allclose(via, clip[:, :3] / clip[:, 3:], atol=1e-5)


def test_glsl_sees_the_same_transform(ctx):
    """Upload view @ proj as bytes; the GPU's u_m * p equals numpy's p @ m."""
    from app.gpu.programs import ShaderLibrary

    lib = ShaderLibrary(ctx)
    h = lib.compute("common/test_transform.comp")
    m = math3d.look_at((2, 3, 4), (0, 0.5, 0)) @ math3d.perspective(60, 1.3, 0.5, 50)
    pts = np.array([[0.1, 0.2, 0.3, 1.0], [-1, 2, -0.5, 1.0]], np.float32)
    buf = ctx.buffer(pts.tobytes())
    h.program["u_m"].write(m.astype(np.float32).tobytes())
    buf.bind_to_storage_buffer(0)
    h.program.run(group_x=1)
    got = np.frombuffer(buf.read(), np.float32).reshape(2, 4)
    want = pts.astype(np.float64) @ m.astype(np.float64)
    assert np.allclose(got, want, rtol=1e-5, atol=1e-5)
    buf.release()
    lib.release()


@pytest.mark.parametrize("d", [(0, -1, 0), (0, 1, 0), (1, 0, 0), (0, 0, -1), (1e-9, -1, 0), (0.3, -1, 0.2)])
def test_light_basis_is_orthonormal_for_every_direction(d):
    b = math3d.light_basis(d)
    assert np.all(np.isfinite(b))
    assert np.allclose(b @ b.T, np.eye(3), atol=1e-9)
    assert np.allclose(b[2], np.asarray(d) / np.linalg.norm(d))


STEP_DEG = 0.01
SWITCH_DEG = math.degrees(math.acos(0.999))  # where the old basis swapped its up vector


def _light(colatitude_deg, azimuth_deg):
    """The way light travels, colatitude degrees from straight down."""
    t, a = np.broadcast_arrays(np.radians(colatitude_deg), np.radians(azimuth_deg))
    return np.stack([np.sin(t) * np.cos(a), -np.cos(t), np.sin(t) * np.sin(a)], axis=-1)


def _grid_rotation_per_step(lights):
    """(steps,) angle of the rotation that takes each light's basis to the next one's, and the
    angle between consecutive lights (radians)."""
    bases = np.array([math3d.light_basis(d) for d in lights])
    # For orthonormal bases B0, B1 = R B0: |B1 - B0|_F = |R - I|_F = 2 sqrt(2) sin(angle / 2).
    gap = np.linalg.norm(np.diff(bases, axis=0), axis=(1, 2))
    rotation = 2 * np.arcsin(np.minimum(gap / (2 * math.sqrt(2)), 1.0))
    light_step = 2 * np.arcsin(np.linalg.norm(np.diff(lights, axis=0), axis=1) / 2)
    return rotation, light_step


@pytest.mark.parametrize("azimuth", [0.0, 37.5, 90.0, 225.0])
def test_light_basis_turns_continuously_through_the_pole(azimuth):
    """Through straight down (and the old up-vector switch at 2.56 degrees on both sides) in
    0.01 degree steps, the shadow grid turns with the light and no more: per step, by the
    light's own step (the frame rotates about the one fixed axis of this great circle)."""
    colatitude = np.arange(-10.0, 10.0 + STEP_DEG / 2, STEP_DEG)
    rotation, light_step = _grid_rotation_per_step(_light(colatitude, azimuth))
    assert np.allclose(light_step, math.radians(STEP_DEG), rtol=1e-6)
    assert rotation.max() <= 1.01 * math.radians(STEP_DEG)


@pytest.mark.parametrize("colatitude, turn", [(1.0, 30.0), (SWITCH_DEG, 360.0), (45.0, 30.0), (89.0, 30.0), (135.0, 30.0)])
def test_light_basis_turns_continuously_around_the_pole(colatitude, turn):
    """The azimuth turned in 0.01 degree steps at a fixed angle from straight down (a full turn
    on the old switch circle; elsewhere an arc, the basis being the same up to a rotation about
    the vertical at every azimuth): the grid turns by at most a small multiple of the light's
    step (1 / cos(colatitude / 2) of it: 2.6 at 135 degrees; it grows without bound only near
    straight up, the basis's one singular point)."""
    azimuth = np.arange(0.0, turn + STEP_DEG / 2, STEP_DEG)
    rotation, light_step = _grid_rotation_per_step(_light(colatitude, azimuth))
    assert (light_step > 0).all()
    assert (rotation <= 3.5 * light_step).all()
    assert rotation.max() <= 3.5 * math.radians(STEP_DEG)


def test_light_basis_at_straight_up_is_its_documented_limit():
    """Straight up is the basis's one discontinuity: there it is the limit from the +X side."""
    up = math3d.light_basis((0, 1, 0))
    assert np.allclose(up, [[-1, 0, 0], [0, 0, 1], [0, 1, 0]])
    assert np.allclose(math3d.light_basis(_light(180.0 - 1e-6, 0.0)), up, atol=1e-6)


def test_direction_angles_round_trip():
    for az, el in [(0, 45), (120, 10), (-60, 80)]:
        d = math3d.spherical_direction(az, el)
        assert np.allclose(math3d.direction_angles(d), (az, el), atol=1e-9)
