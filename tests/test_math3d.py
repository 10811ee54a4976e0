"""Camera/light matrices: bytes exactly as GLSL's column-major mat4 expects, float32 always."""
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


def test_direction_angles_round_trip():
    for az, el in [(0, 45), (120, 10), (-60, 80)]:
        d = math3d.spherical_direction(az, el)
        assert np.allclose(math3d.direction_angles(d), (az, el), atol=1e-9)
