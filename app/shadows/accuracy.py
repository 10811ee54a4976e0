"""The error table: each technique's |T - T_ref| against the exact float64 reference
(app/reference/transmittance.py) on the documented point set, one row per settings; the
technique is whichever psm.mode each settings names, sampled through app/shadows/sampling.py."""
from __future__ import annotations

import numpy as np

from app.gpu.context import create_headless_context
from app.reference.transmittance import error_metrics, reference_points, reference_transmittance
from app.scene import light_direction, particles_at, scene_settings
from app.settings import Settings
from app.shadows.sampling import sample_transmittance


def error_table(scene, settings_list, ctx=None, n_cloud: int = 2048, grid: int = 40) -> list[dict]:
    """One row per settings: the technique's error against the exact reference on the point set.

    ``settings_list`` holds Settings or dicts of overrides (applied over the scene's settings).
    Rows: resolution, depth, format, coverage, and rmse/p99/max for cloud, receivers and all.
    The reference is computed once per distinct particle set and light.
    """
    own_ctx = ctx is None
    if own_ctx:
        ctx = create_headless_context()
    rows, cache = [], {}
    try:
        for entry in settings_list:
            s = entry.copy() if isinstance(entry, Settings) else scene_settings(scene)
            if not isinstance(entry, Settings):
                s.update(dict(entry))
            particles = particles_at(scene, s)
            light = light_direction(scene, s)
            key = (particles.position.tobytes(), particles.radius.tobytes(), particles.alpha.tobytes(), light.tobytes())
            if key not in cache:
                ps = reference_points(scene, particles, light, n_cloud=n_cloud, grid=grid)
                cache[key] = (ps, reference_transmittance(particles.position, particles.radius, particles.alpha, light, ps.points))
            ps, t_ref = cache[key]
            t = sample_transmittance(ctx, scene, s, ps.points)
            row = {"mode": s["psm.mode"], "resolution": s["psm.resolution"], "depth": s["psm.depth"],
                   "format": s["psm.format"], "voxelize": s["psm.voxelize"], "coverage": s["psm.coverage"],
                   "particles": particles.count,
                   "particles_alpha": s["particles.alpha"]}  # None: as the scene's emitters say
            for name, sel in (("cloud", ps.subset == "cloud"), ("receivers", ps.subset == "receivers"),
                              ("all", np.ones(len(ps.subset), bool))):
                for metric, value in error_metrics(t[sel], t_ref[sel]).items():
                    row[f"{name}_{metric}"] = value
            rows.append(row)
    finally:
        if own_ctx:
            ctx.release()
    return rows
