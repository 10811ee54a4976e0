"""app/shadows/sampling.py: particle_transmittance() at any number of world points. Past 65535
work groups of 64 (4,194,240 points) a 1-D dispatch is over GL_MAX_COMPUTE_WORK_GROUP_COUNT:
GL runs nothing, and every transmittance read back was 0 with no error. The dispatch is a 2-D
grid; the checks below run it just past that count through a technique whose T is the point's
x coordinate, so a point written to the wrong slot, or not at all, shows."""
from __future__ import annotations

import numpy as np
import pytest

import app.shadows.sampling as sampling
from app.errors import GpuError, PsmlabError
from app.gpu.limits import GL_MINIMUM
from app.shadows.sampling import sample_groups, sample_points
from app.shadows.technique import ParticleShadowBinding
from conftest import small_settings

GROUP = 64  # SAMPLE_POINTS_GROUP, written down independently: points per work group
ONE_ROW = 65535 * GROUP  # the most points a 1-D dispatch of GL's guaranteed 65535 groups covers


class _XBinding(ParticleShadowBinding):
    """T = the point's x: a technique whose every answer says which point it was."""
    technique = "x"

    def __init__(self, glsl):
        self.glsl = str(glsl)

    def bind(self, program, first_unit: int) -> int:
        return 0


class _Frame:
    """What sample_points reads of a frame: its context and the particle-shadow binding."""

    def __init__(self, ctx, binding):
        self.ctx, self.binding = ctx, binding

    def __getitem__(self, name):
        assert name == "particle_shadow"
        return self.binding


@pytest.fixture
def x_frame(ctx, tmp_path):
    glsl = tmp_path / "x_technique.glsl"
    glsl.write_text("float particle_transmittance(vec3 world) {\n    return world.x;\n}\n")
    return _Frame(ctx, _XBinding(glsl))


@pytest.mark.parametrize("count", [ONE_ROW + 1, ONE_ROW + GROUP + 7])
def test_points_past_65535_work_groups_are_each_sampled_once(x_frame, count):
    pts = np.zeros((count, 3))
    pts[:, 0] = np.arange(count)  # whole numbers below 2**24: exact in float32
    t = sample_points(x_frame, pts)
    assert t.shape == (count,)
    assert np.array_equal(t, np.arange(count, dtype=np.float64))


def test_psm_off_is_one_everywhere_past_65535_work_groups(make_renderer, default_scene):
    """The real technique path: psm.mode=off's T is 1 at every point by definition."""
    r = make_renderer(default_scene, small_settings(default_scene, **{"psm.mode": "off", "render.size": (32, 32)}))
    r.render()
    pts = np.zeros((ONE_ROW + 1, 3))
    pts[:, 1] = np.linspace(-5.0, 5.0, len(pts))
    t = sample_points(r, pts)
    assert t.shape == (ONE_ROW + 1,) and (t == 1.0).all()


@pytest.mark.parametrize("count", [1, GROUP, GROUP + 1, ONE_ROW, ONE_ROW + 1, 3 * ONE_ROW + 5, (1 << 27) // 16])
def test_the_grid_covers_every_point_within_the_counts_gl_guarantees(count):
    """Up to the most points one call takes (GL's 128 MiB storage block of vec4)."""
    x, y, z = sample_groups(count)
    limit = GL_MINIMUM["GL_MAX_COMPUTE_WORK_GROUP_COUNT"]
    assert 1 <= x <= limit[0] and 1 <= y <= limit[1] and z == 1
    assert x * y * GROUP >= count  # every point has an invocation
    assert (x * (y - 1)) * GROUP < count  # and no whole row of groups is idle


def test_points_over_the_largest_storage_block_are_refused(x_frame, monkeypatch):
    """A shader sees only the first GL_MAX_SHADER_STORAGE_BLOCK_SIZE bytes of a binding: the
    points past it would be read as zeros. (The limit is lowered here: 128 MiB is 8M points.)"""
    monkeypatch.setattr(sampling, "max_storage_block_bytes", lambda ctx: 16 * 100)
    assert len(sample_points(x_frame, np.zeros((100, 3)))) == 100
    with pytest.raises(GpuError, match=r"101 points .* at most 100 points"):
        sample_points(x_frame, np.zeros((101, 3)))


def test_points_beyond_float32_are_refused(x_frame):
    """The GPU reads float32: 1e300 became inf, with only numpy's RuntimeWarning."""
    with pytest.raises(PsmlabError, match="float32"):
        sample_points(x_frame, np.array([[0.0, 1e300, 0.0]]))
