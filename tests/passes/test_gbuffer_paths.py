"""render.gbuffer_path (app/passes/geometry.py): the compute path (a visibility buffer resolved per
pixel) gives the fragment path's G-buffer: the same coverage and normals, albedo within one 8-bit
step, position and linear depth within float32 rounding of the depth, the final image within one
step, at odd sizes (partial work groups), 1x1 and every work-group shape; and its positions lie
where a float64 ray cast of the scene's ground and boxes puts them."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import small_settings
from app.passes.screen import GROUP_SHAPES

SIZES = ((37, 23), (1, 1), (192, 108))
DEPTH_REL = 1e-4  # position and linear depth: float32 rounding, relative to the depth


def _gbuffer(make_renderer, scene, size, path, group="8x8", **overrides):
    s = small_settings(scene, **{"render.size": size, "render.gbuffer_path": path, "render.screen_group_shape": group,
                                 **overrides})
    r = make_renderer(scene, s)
    frame = r.render()
    w, h = size
    read = lambda name, dtype, c: np.frombuffer(frame[name].read(), dtype).reshape(h, w, c).astype(np.float64)
    out = {"linear_depth": read("gbuffer.linear_depth", np.float32, 1)[..., 0],
           "normal": read("gbuffer.normal", np.float16, 4), "albedo": read("gbuffer.albedo", np.uint8, 4),
           "position": read("gbuffer.position", np.float32, 4), "color": r.read_color().astype(np.int32)}
    assert r.ctx.error == "GL_NO_ERROR"
    camera = frame.camera
    r.release()
    return out, camera


def _assert_same_gbuffer(g, ref, where):
    covered = ref["linear_depth"] > 0
    assert np.array_equal(g["linear_depth"] > 0, covered), where
    assert np.array_equal(g["normal"], ref["normal"]), where
    assert np.abs(g["albedo"] - ref["albedo"]).max() <= 1, where
    tol = DEPTH_REL * ref["linear_depth"] + 1e-6
    assert (np.abs(g["linear_depth"] - ref["linear_depth"]) <= tol).all(), where
    assert (np.abs(g["position"] - ref["position"]).max(axis=-1) <= tol).all(), where
    assert (g["position"][~covered] == 0).all() and (g["albedo"][~covered] == 0).all(), where  # sky: the clear's zeros
    assert np.abs(g["color"] - ref["color"]).max() <= 1, where


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_compute_gbuffer_equals_fragment_within_rounding(ctx, make_renderer, default_scene, size):
    ref, _ = _gbuffer(make_renderer, default_scene, size, "fragment")
    if size[0] > 1:
        assert 0.2 < (ref["linear_depth"] > 0).mean() < 1.0  # ground, boxes and sky in view
    for group in (GROUP_SHAPES if size == SIZES[-1] else GROUP_SHAPES[:1]):
        g, _ = _gbuffer(make_renderer, default_scene, size, "compute", group)
        _assert_same_gbuffer(g, ref, f"group {group} at {size}")


def _ray_cast(scene, camera, size):
    """(hit position, normal, albedo, linear depth) per pixel of the nearest front face of the
    ground quad (y = 0, facing +y) and the boxes, in float64; linear depth 0 where none."""
    w, h = size
    x, y = np.meshgrid((np.arange(w) + 0.5) / w * 2 - 1, (np.arange(h) + 0.5) / h * 2 - 1)
    inv = np.linalg.inv(camera.view.astype(np.float64) @ camera.proj.astype(np.float64))
    far = np.stack([x, y, np.ones_like(x), np.ones_like(x)], -1) @ inv
    eye = np.asarray(camera.eye, np.float64)
    d = far[..., :3] / far[..., 3:] - eye
    best = np.full((h, w), np.inf)
    normal, albedo = np.zeros((h, w, 3)), np.zeros((h, w, 3))

    def keep(t, n, a):
        p = eye + d * t[..., None]
        depth = -(np.concatenate([p, np.ones((h, w, 1))], -1) @ camera.view.astype(np.float64))[..., 2]
        ok = (t > 0) & (t < best) & (depth >= camera.near) & (depth <= camera.far)
        best[ok] = t[ok]
        normal[ok], albedo[ok] = n[ok] if n.ndim == 3 else n, a

    with np.errstate(divide="ignore", invalid="ignore"):
        half = scene.ground_size / 2
        if eye[1] > 0:  # the ground's one face, culled from below
            t = -eye[1] / d[..., 1]
            p = eye + d * t[..., None]
            inside = (np.abs(p[..., 0]) <= half) & (np.abs(p[..., 2]) <= half)
            keep(np.where(inside, t, np.inf), np.array([0.0, 1.0, 0.0]), scene.ground_albedo)
        for b in scene.boxes:
            lo, hi = np.asarray(b.center) - np.asarray(b.size) / 2, np.asarray(b.center) + np.asarray(b.size) / 2
            t1, t2 = (lo - eye) / d, (hi - eye) / d
            near_t = np.minimum(t1, t2)
            t_in, t_out = near_t.max(-1), np.maximum(t1, t2).min(-1)
            axis = near_t.argmax(-1)
            n = np.zeros((h, w, 3))
            np.put_along_axis(n, axis[..., None], -np.sign(np.take_along_axis(d, axis[..., None], -1)), -1)
            keep(np.where(t_in <= t_out, t_in, np.inf), n, b.albedo)
    position = eye + d * np.where(np.isfinite(best), best, 0)[..., None]
    depth = -(np.concatenate([position, np.ones((h, w, 1))], -1) @ camera.view.astype(np.float64))[..., 2]
    return position, normal, albedo, np.where(np.isfinite(best), depth, 0.0)


def test_compute_gbuffer_positions_are_the_ray_cast_hits(ctx, make_renderer, default_scene):
    size = (192, 108)
    g, camera = _gbuffer(make_renderer, default_scene, size, "compute", "16x8")
    position, normal, albedo, depth = _ray_cast(default_scene, camera, size)
    covered, hit = g["linear_depth"] > 0, depth > 0
    # coverage is the rasterizer's (vertices snapped to 1/256 pixel): it may differ at silhouettes only
    assert (covered != hit).mean() < 0.01
    same = covered & hit & np.all(np.abs(g["normal"][..., :3] - normal) < 1e-3, axis=-1)
    assert same.sum() > 0.99 * hit.sum()
    tol = DEPTH_REL * depth[same] + 1e-6
    assert (np.abs(g["position"][same][:, :3] - position[same]).max(-1) <= tol).all()
    assert (np.abs(g["linear_depth"][same] - depth[same]) <= tol).all()
    assert np.abs(g["albedo"][same][:, :3] - np.round(albedo[same] * 255)).max() <= 1


def test_a_mesh_past_the_visibility_buffer_is_refused_before_drawing(ctx, make_renderer, default_scene, monkeypatch):
    """A triangle index the float target cannot hold exactly is refused with a message naming the
    setting and the way out; the fragment path draws the same mesh."""
    import app.passes.geometry as geometry
    from app.errors import GpuError

    triangles = 2 + 12 * len(default_scene.boxes)  # the ground's two and each box's twelve
    monkeypatch.setattr(geometry, "MAX_TRIANGLES", triangles)
    r = make_renderer(default_scene, small_settings(default_scene, **{"render.size": (16, 9), "render.gbuffer_path": "compute"}))
    with pytest.raises(GpuError, match=f"{triangles} triangles.*render.gbuffer_path=fragment"):
        r.render()
    s = r.settings.copy()
    s.set("render.gbuffer_path", "fragment")
    r.settings = s
    r.render()
    assert ctx.error == "GL_NO_ERROR"
