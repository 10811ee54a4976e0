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
SWITCH_DEG = math.degrees(math.acos(0.999))  # where light_basis swaps its up vector


def _light(colatitude_deg, azimuth_deg):
    """The way light travels, colatitude degrees from straight down."""
    t, a = np.broadcast_arrays(np.radians(colatitude_deg), np.radians(azimuth_deg))
    return np.stack([np.sin(t) * np.cos(a), -np.cos(t), np.sin(t) * np.sin(a)], axis=-1)


def _rotation_per_step(bases):
    """(steps,) angle (radians) of the rotation taking each basis to the next one."""
    # For orthonormal bases B0 and B1 = R B0: |B1 - B0|_F = |R - I|_F = 2 sqrt(2) sin(angle / 2).
    gap = np.linalg.norm(np.diff(np.asarray(bases), axis=0), axis=(1, 2))
    return 2 * np.arcsin(np.minimum(gap / (2 * math.sqrt(2)), 1.0))


def _sweep(lights):
    """The frames' bases of a light moving through ``lights``, and the light's angle per step."""
    tracker = math3d.LightBasis()
    bases = [tracker.update(d) for d in lights]
    light_step = 2 * np.arcsin(np.linalg.norm(np.diff(lights, axis=0), axis=1) / 2)
    return bases, light_step


PATHS = {  # name -> lights in 0.01 degree steps
    # through straight down, and light_basis's up-vector switch 2.56 degrees on either side
    **{f"through down, azimuth {a}": _light(np.arange(-10.0, 10.0 + STEP_DEG / 2, STEP_DEG), a) for a in (0.0, 37.5, 90.0)},
    "through straight up": _light(np.arange(170.0, 190.0 + STEP_DEG / 2, STEP_DEG), 20.0),
    "around down on the switch circle": _light(SWITCH_DEG, np.arange(0.0, 90.0 + STEP_DEG / 2, STEP_DEG)),
    "around down at 1 degree": _light(1.0, np.arange(0.0, 30.0 + STEP_DEG / 2, STEP_DEG)),
    "around up at 1 degree": _light(179.0, np.arange(0.0, 30.0 + STEP_DEG / 2, STEP_DEG)),
}


@pytest.mark.parametrize("path", PATHS)
def test_light_basis_turns_continuously_with_the_light(path):
    """The light swept in 0.01 degree steps, through and around both poles (light_basis turns
    its grid by 90 degrees at the switch): per step, the frames' grid turns by the light's own
    step and no more (shortest rotations: never about the light)."""
    lights = PATHS[path]
    bases, light_step = _sweep(lights)
    rotation = _rotation_per_step(bases)
    assert light_step.min() > 0 and light_step.max() <= math.radians(STEP_DEG) * 1.0001
    assert (rotation <= light_step * 1.001 + 1e-9).all()
    for b, d in zip(bases[::500], lights[::500]):
        assert np.allclose(b @ b.T, np.eye(3), atol=1e-9) and np.allclose(b[2], d)
    # What the sweep guards against: each direction's own basis jumps on the paths near down.
    if path.startswith("through down"):
        assert _rotation_per_step([math3d.light_basis(d) for d in lights]).max() > math.radians(45)


def test_light_basis_of_a_still_light_is_its_own_and_stays_bit_for_bit():
    tracker = math3d.LightBasis()
    first = tracker.update((0.55, -0.9, 0.25))
    assert first.tobytes() == math3d.light_basis((0.55, -0.9, 0.25)).tobytes()
    for _ in range(3):
        assert tracker.update((0.55, -0.9, 0.25)).tobytes() == first.tobytes()
    first[:] = 0  # the caller's copy
    assert tracker.update((0.55, -0.9, 0.25)).tobytes() == math3d.light_basis((0.55, -0.9, 0.25)).tobytes()


def test_light_basis_of_a_light_reversed_in_one_step_is_valid():
    tracker = math3d.LightBasis()
    tracker.update((0.0, -1.0, 0.3))
    b = tracker.update((0.0, 1.0, -0.3))  # no shortest rotation: the direction's own basis
    assert np.allclose(b, math3d.light_basis((0.0, 1.0, -0.3)))


def test_direction_angles_round_trip():
    for az, el in [(0, 45), (120, 10), (-60, 80)]:
        d = math3d.spherical_direction(az, el)
        assert np.allclose(math3d.direction_angles(d), (az, el), atol=1e-9)
