"""Off-screen low-resolution particles (particles.resolution = half / quarter, app/passes/
particles_offscreen.py) against the full-res draw on the default test scene: the error stays
within the stated bounds, sits at the depth edges, and the edge refinement removes it there;
odd and 1x1 sizes, no visible particle and full overdraw stay finite and error-free.

The tolerances were measured on llvmpipe at 192x108 (2048 particles; psmlab accuracy --suite
particles prints the same table): mean |difference| over the covered pixels 0.95 (half) and
2.15 (quarter) /255 without edge refinement, 0.79 and 1.31 with it, 0 at the edge pixels with
it. The bounds below leave ~50% headroom.
"""
import numpy as np
import pytest

from app.capture import render_headless
from app.errors import PsmlabError
from app.passes.particles_error import PATHS, depth_edge_mask, particle_errors
from app.passes.particles_offscreen import lowres_size, lowres_view_proj
from app.settings import Settings
from app.ssao.reference import texture_to_array
from tests.conftest import small_settings

# (resolution, edge_refine) -> bound on the mean |difference| (1/255) over the covered pixels
MEAN_BOUND = {("half", False): 1.5, ("half", True): 1.2, ("quarter", False): 3.2, ("quarter", True): 2.0}
PER_PARTICLE_MEAN_BOUND = 1.6  # psm.fetch=particle: measured 1.07 at small_settings on llvmpipe
PER_VERTEX_4_MEAN_BOUND = 0.5  # psm.fetch=vertex, 4x4 cells: measured 0.34 at small_settings on llvmpipe


@pytest.fixture(scope="module")
def errors(gl_session, default_scene):
    rows = particle_errors(gl_session, default_scene, small_settings(default_scene), PATHS)
    assert gl_session.error == "GL_NO_ERROR"
    return {(r["resolution"], r["edge_refine"]) + (("tiled",) if r["blend"] == "tiled" else ())
            + (("vertex",) if r["expand"] == "vertex" else ()) + (("particle",) if r["fetch"] == "particle" else ())
            + ((f"grid {r['fetch_grid']}",) if r["fetch"] == "vertex" else ()): r
            for r in rows}


def test_the_full_res_reference_is_deterministic_and_covers_the_plume(errors, gl_session, default_scene):
    """The full-res row is the reference itself (particle_errors does not render it twice), so its
    zero error says nothing; what makes the other rows' errors theirs is that the reference comes
    out bit for bit the same from a fresh renderer, and covers the pixels the particles change."""
    from app.passes.particles_error import REFERENCE, render_image

    s = small_settings(default_scene)
    first, second = (render_image(gl_session, default_scene, s, REFERENCE)[0] for _ in range(2))
    assert np.array_equal(first, second)
    bare = render_image(gl_session, default_scene, s, {"particles.count": 0})[0]
    covered = int((np.abs(first - bare).max(axis=-1) > 0).sum())
    assert covered == errors[("full", False)]["covered"] and covered > 500  # the plume covers a good part


def test_vertex_pulled_quads_draw_the_geometry_shader_s_image(errors):
    row = errors[("full", False, "vertex")]
    assert row["covered"] == errors[("full", False)]["covered"]
    assert row["all"]["mean"] < 0.01 and row["all"]["p99"] <= 1.0, row["all"]  # rasterization rounding at most


def test_shadow_per_particle_is_a_path_measured_against_the_per_pixel_fetch(errors):
    """psm.fetch=particle (one particle-shadow fetch a particle, at its centre) covers the same
    pixels as the per-pixel reference and differs from it only by the shadow's variation across
    each particle: some error, within a few 1/255 on the test scene."""
    row = errors[("full", False, "particle")]
    assert row["covered"] == errors[("full", False)]["covered"]
    assert 0.0 < row["all"]["mean"] <= PER_PARTICLE_MEAN_BOUND, row["all"]


def test_shadow_per_vertex_converges_to_the_per_pixel_fetch(errors):
    """psm.fetch=vertex: the finer the tessellation, the closer to the per-pixel reference, and
    every grid closer than the one fetch at the centre; the same pixels covered (the cells tile
    the quad exactly)."""
    covered = errors[("full", False)]["covered"]
    means = [errors[key]["all"]["mean"] for key in
             (("full", False, "particle"), ("full", False, "grid 2"), ("full", False, "grid 4"))]
    assert all(a > b > 0.0 for a, b in zip(means, means[1:])), means
    assert means[2] <= PER_VERTEX_4_MEAN_BOUND, means
    for key in (("full", False, "grid 2"), ("full", False, "grid 4")):
        assert errors[key]["covered"] == covered, key


@pytest.mark.parametrize("fetch, grid, expand", [("particle", 4, "geometry"), ("vertex", 2, "geometry"),
                                                 ("vertex", 4, "geometry"), ("vertex", 4, "vertex")])
def test_without_a_particle_shadow_every_fetch_draws_one_image(gl_session, default_scene, fetch, grid, expand):
    """With psm.mode=off the particle transmittance is 1 everywhere: where it is fetched cannot
    matter, so each fetch's image is the reference's exactly (the tessellated quads too: their
    cells cover the pixels the quad covers, each once)."""
    rows = particle_errors(gl_session, default_scene, small_settings(default_scene, **{"psm.mode": "off"}),
                           [("full", False, "raster", expand, fetch, grid)])
    assert rows[0]["covered"] > 500 and rows[0]["all"]["mean"] == 0.0 and rows[0]["all"]["p99"] == 0.0


@pytest.mark.parametrize("path", sorted(MEAN_BOUND))
def test_low_res_path_agrees_with_full_res_within_its_bound(errors, path):
    row = errors[path]
    assert 0.0 < row["all"]["mean"] <= MEAN_BOUND[path], row["all"]
    assert row["all"]["off"] < 0.4, row["all"]


@pytest.mark.parametrize("resolution", ("half", "quarter"))
def test_error_concentrates_at_depth_edges(errors, resolution):
    row = errors[(resolution, False)]
    assert row["edges"]["pixels"] > 20
    assert row["edges"]["mean"] > 2.0 * row["elsewhere"]["mean"], (row["edges"], row["elsewhere"])


@pytest.mark.parametrize("resolution", ("half", "quarter"))
def test_edge_refinement_removes_the_edge_error(errors, resolution):
    plain, refined = errors[(resolution, False)], errors[(resolution, True)]
    assert refined["edges"]["mean"] < 0.25 * plain["edges"]["mean"], (plain["edges"], refined["edges"])
    assert refined["all"]["mean"] < plain["all"]["mean"]


@pytest.mark.parametrize("path", [("full", False, "tiled"), ("half", True, "tiled")])
def test_tiled_blend_rows_are_measured_like_the_others(errors, path):
    """The tiled blend (app/passes/particles_tiled.py) differs from the raster draw of its own
    resolution by rounding only (tests/particles/test_particles_tiled.py): full-res within
    0.6/255 on average and 2/255 at most, half + refine as close to full as half + refine."""
    row, raster = errors[path], errors[path[:2]]
    if path[0] == "full":
        assert 0.0 < row["all"]["mean"] <= 0.6 and row["all"]["p99"] <= 2.0, row["all"]
    else:
        assert abs(row["all"]["mean"] - raster["all"]["mean"]) <= 0.3, (row["all"], raster["all"])


def test_quarter_is_further_off_than_half(errors):
    assert errors[("quarter", False)]["all"]["mean"] > errors[("half", False)]["all"]["mean"]


def _render(ctx, scene, **overrides):
    s = small_settings(scene, **overrides)
    renderer, frame = render_headless(ctx, scene, s, debug=True)
    assert ctx.error == "GL_NO_ERROR"
    return renderer, frame


@pytest.mark.parametrize("size", [(97, 61), (1, 1)])
@pytest.mark.parametrize("resolution", ("half", "quarter"))
def test_odd_and_one_pixel_sizes_render_finite(ctx, default_scene, size, resolution):
    renderer, frame = _render(ctx, default_scene, **{"render.size": size, "particles.resolution": resolution})
    try:
        off = renderer.pass_named("particles").offscreen
        assert off.particles.size == lowres_size(size, {"half": 2, "quarter": 4}[resolution])
        hdr = texture_to_array(frame["hdr"])
        assert hdr.shape[:2] == (size[1], size[0]) and np.isfinite(hdr).all()
    finally:
        renderer.release()


def test_targets_follow_size_and_factor_changes(ctx, default_scene):
    renderer, _ = _render(ctx, default_scene, **{"particles.resolution": "half"})
    try:
        off = renderer.pass_named("particles").offscreen
        assert off.particles.size == (96, 54)
        renderer.settings.update({"render.size": (97, 61), "particles.resolution": "quarter"})
        renderer.render()
        assert ctx.error == "GL_NO_ERROR"
        assert off.particles.size == (25, 16) and off.minmax.size == (25, 16)
        assert off.memory_bytes() == 25 * 16 * (8 + 8 + 4)
        renderer.settings.update({"particles.resolution": "full"})
        renderer.render()
        assert ctx.error == "GL_NO_ERROR" and off.memory_bytes() == 0  # released, not kept
    finally:
        renderer.release()


def _no_particles_image(ctx, scene, **overrides):
    renderer, _ = _render(ctx, scene, **{**overrides, "particles.count": 0})
    try:
        return renderer.read_color()
    finally:
        renderer.release()


def _turned_away(ctx, scene, **overrides):
    """An image with the camera 40 units off, looking away from the plume (the reference is
    the full-res draw of the same view); and the off-screen (C, T) target, if there is one."""
    from app.renderer import Renderer

    renderer = Renderer(ctx, scene, small_settings(scene, **overrides), debug=True)
    try:
        renderer.camera.target = np.array([30.0, 1.6, 30.0])
        renderer.camera.distance, renderer.camera.yaw_deg, renderer.camera.pitch_deg = 5.0, 225.0, 10.0
        frame = renderer.render()
        assert ctx.error == "GL_NO_ERROR"
        assert np.isfinite(texture_to_array(frame["hdr"])).all()
        off = renderer.pass_named("particles").offscreen
        ct = texture_to_array(off.particles) if overrides.get("particles.resolution", "full") != "full" else None
        return renderer.read_color(), ct
    finally:
        renderer.release()


@pytest.mark.parametrize("resolution", ("half", "quarter"))
def test_particles_out_of_view_leave_the_scene_exactly(ctx, default_scene, resolution):
    """No particle on screen: C = 0, T = 1 everywhere, and hdr * 1 + 0 is the full-res image."""
    img, ct = _turned_away(ctx, default_scene, **{"particles.resolution": resolution})
    assert np.all(ct[..., :3] == 0.0) and np.all(ct[..., 3] == 1.0)
    assert np.array_equal(img, _turned_away(ctx, default_scene, **{"particles.resolution": "full"})[0])


@pytest.mark.parametrize("resolution", ("full", "half", "quarter"))
def test_every_pixel_covered_many_times_stays_finite(ctx, default_scene, resolution):
    renderer, frame = _render(ctx, default_scene, **{"particles.resolution": resolution, "particles.radius": 60.0,
                                                     "particles.count": 256})
    try:
        hdr = texture_to_array(frame["hdr"])
        assert np.isfinite(hdr).all()
        assert not np.array_equal(renderer.read_color(), _no_particles_image(ctx, default_scene))
    finally:
        renderer.release()


@pytest.mark.parametrize("size,factor", [((192, 108), 2), ((97, 61), 4), ((1, 1), 4)])
def test_lowres_projection_puts_texel_centres_on_their_tiles(size, factor):
    """A point at full-res pixel x lands at low-res pixel x / factor (closed form), odd sizes too."""
    rng = np.random.default_rng(1)
    view_proj = rng.normal(size=(4, 4))
    low = lowres_size(size, factor)
    assert low == (int(np.ceil(size[0] / factor)), int(np.ceil(size[1] / factor)))
    m = lowres_view_proj(view_proj, size, factor).astype(np.float64)
    for _ in range(20):
        world = np.append(rng.normal(size=3), 1.0)
        full, lo = world @ view_proj, world @ m
        full_px = (full[:2] / full[3] + 1) / 2 * np.array(size)
        low_px = (lo[:2] / lo[3] + 1) / 2 * np.array(low)
        np.testing.assert_allclose(low_px, full_px / factor, rtol=1e-4, atol=1e-4)


def test_depth_edge_mask_marks_tiles_that_straddle_a_step():
    depth = np.full((6, 6), 5.0)  # top row first
    depth[:, 3:] = 10.0  # a step between columns 2 and 3
    depth[0, 0] = 0.0  # sky: the far plane
    mask = depth_edge_mask(depth, 100.0, 2)
    # GL tiles from the bottom-left: columns (2, 3) form one tile, rows pair from the bottom.
    expected = np.zeros((6, 6), bool)
    expected[:, 2:4] = True
    expected[0:2, 0:2] = True  # the sky pixel's tile (top-left, rows 0-1 from the top)
    assert np.array_equal(mask, expected)


def test_unknown_resolution_is_refused_by_name():
    with pytest.raises(PsmlabError, match="particles.resolution"):
        Settings({"particles.resolution": "eighth"})


def test_accuracy_command_prints_the_particles_table():
    import subprocess
    import sys

    from app import ROOT

    proc = subprocess.run([sys.executable, "-m", "app", "accuracy", "--suite", "particles", "--size", "96x54"],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| half") or line.startswith("| quarter")]
    assert len(rows) == 5 and "| full, tiled |" in proc.stdout and "over the" in proc.stdout and "96x54" in proc.stdout


def test_unknown_resolution_on_the_command_line_exits_2():
    import subprocess
    import sys

    from app import ROOT

    proc = subprocess.run([sys.executable, "-m", "app", "accuracy", "--suite", "particles", "--set",
                           "particles.resolution=eighth"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 2 and "particles.resolution" in proc.stderr and "Traceback" not in proc.stderr
