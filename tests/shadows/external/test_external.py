"""psm.mode=external (app/shadows/external/): it shadows the receivers like the PSM, never the particles."""
from __future__ import annotations

import numpy as np

from app.scene import scene_from_dict
from conftest import small_settings
from shadow_frames import park_framebuffer  # noqa: F401 (fixture)


def test_ground_is_darker_under_the_cloud_with_psm_and_external(ctx, make_renderer, default_scene):
    s = small_settings(default_scene, **{"ssao.enabled": False, "render.size": (256, 144)})
    images = {}
    for mode in ("off", "psm", "external"):
        sm = s.copy()
        sm["psm.mode"] = mode
        r = make_renderer(default_scene, sm)
        r.render()
        images[mode] = r.read_color()[..., :3].astype(np.float64)
        frame = r.last_frame
    # A ground point whose light ray goes through the plume's centre; and one far from it.
    centre = frame.particles.position.mean(axis=0).astype(np.float64)
    shadowed = centre - frame.light_dir * (centre[1] / frame.light_dir[1])
    lit = np.array([-8.0, 0.0, 8.0])

    def pixel(img, p):
        clip = np.append(p, 1.0) @ frame.camera.view_proj.astype(np.float64)
        ndc = clip[:3] / clip[3]
        w, h = frame.size
        x, y = int((ndc[0] * 0.5 + 0.5) * w), int((0.5 - ndc[1] * 0.5) * h)
        return img[y - 1:y + 2, x - 1:x + 2].mean()

    for mode in ("psm", "external"):
        assert pixel(images[mode], shadowed) < pixel(images["off"], shadowed) - 10, mode
        assert abs(pixel(images[mode], lit) - pixel(images["off"], lit)) < 1.0, mode


def test_external_does_not_self_shadow_particles(ctx, make_renderer):
    # Nothing but sky behind the particles: their pixels show their own lighting only.
    scene = scene_from_dict({"ground": {"size": 0.001}, "camera": {"target": [0, 3, 0], "distance": 9, "pitch": 0},
                             "emitters": [{"count": 1500, "center": [0, 3, 0], "extent": [1.5, 1.0, 1.5],
                                           "alpha": 0.4, "radius": 0.35, "motion": 0}]})
    images = {}
    for mode in ("off", "external", "psm"):
        r = make_renderer(scene, small_settings(scene, **{"psm.mode": mode, "particles.count": 1500, "ssao.enabled": False}))
        r.render()
        images[mode] = r.read_color()[..., :3].astype(np.int32)
    assert np.array_equal(images["external"], images["off"])
    covered = np.abs(images["psm"] - images["off"]).max(axis=2) > 0
    assert covered.mean() > 0.02  # the PSM does self-shadow them
    assert (images["psm"] <= images["off"]).all()
