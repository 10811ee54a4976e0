"""app/bench/configs.py: the sparse scene is sparse where the coverage optimization looks."""
from __future__ import annotations

import numpy as np

from app.bench.configs import SPARSE_SCENE


def test_sparse_scene_leaves_most_light_rays_empty():
    from app.shadows.psm.volume import fit_particles
    from app.scene import light_direction, load_scene, particles_at, scene_settings

    scene = load_scene(SPARSE_SCENE)
    s = scene_settings(scene)
    p = particles_at(scene, s)
    vol = fit_particles(p, light_direction(scene, s))
    uv = vol.to_volume(p.position)[:, :2]
    r = p.radius[:, None] / vol.extent[:2]
    lo = np.clip(np.floor((uv - r) * 8), 0, 7).astype(int)
    hi = np.clip(np.floor((uv + r) * 8), 0, 7).astype(int)
    tiles = np.zeros((8, 8), bool)
    for (x0, y0), (x1, y1) in zip(lo, hi):
        tiles[y0:y1 + 1, x0:x1 + 1] = True
    assert p.count == 8192
    assert tiles.sum() <= 16  # at most a quarter of the 8x8 coverage tiles hold a particle
