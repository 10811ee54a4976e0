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


def test_the_targets_configurations_run_first():
    """A sweep cut short by a time limit still judges the PSM and SSAO targets: every
    configuration a target reads lies in the first tier of its suite's order."""
    from bench_hand_made import hand_made_run

    from app.bench.configs import _psm_tier, _ssao_tier, psm_configs, ssao_configs

    doc = hand_made_run()
    for suite, configs, tier in (("psm", psm_configs(False), _psm_tier), ("ssao", ssao_configs(False), _ssao_tier)):
        first = sum(1 for c in configs if tier(c) == 0)
        assert [tier(c) for c in configs] == sorted(tier(c) for c in configs)  # tiers in order
        position = {row["label"]: i for i, row in enumerate(r for r in doc["configs"] if r["suite"] == suite)}
        used = [t["config"] for t in doc["targets"] if t.get("config") in position]
        assert used, suite
        assert all(position[label] < first for label in used), [(label, position[label], first) for label in used]
