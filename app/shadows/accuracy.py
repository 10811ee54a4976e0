"""The error table: each technique's |T - T_ref| against the exact float64 reference
(app/reference/transmittance.py) on the documented point set, one row per settings; the
technique is whichever psm.mode each settings names, sampled through app/shadows/sampling.py.

The techniques table (``psmlab accuracy --suite techniques``): every technique (TECHNIQUE_RUNS)
on the dense, sparse, sheets, layers and thick scenes (TECHNIQUE_SCENES; sheets and layers are
made to break FOM and the moments, thick is the dense scene made opaque, issue 36), with its GPU
memory; ``technique_label`` names a configuration
the same way here, in the bench and in the plots."""
from __future__ import annotations

import numpy as np

from app.gpu.context import create_headless_context
from app.reference.transmittance import error_metrics, reference_points, reference_transmittance
from app.scene import light_direction, particles_at, scene_settings
from app.settings import Settings
from app.shadows.moments.reconstruction import variant_label
from app.shadows.psm.volume import fit_particles
from app.shadows.sampling import sample_transmittance


LIT = 0.99  # the exact T above which a point is fully lit
DARK = 0.5  # and below which a technique's T reads it as shadowed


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
            stats = {}
            t = sample_transmittance(ctx, scene, s, ps.points, stats)
            row = {"mode": s["psm.mode"], "label": technique_label(s), "memory_bytes": stats.get("psm.memory_bytes"),
                   "resolution": s["psm.resolution"], "depth": s["psm.depth"],
                   "format": s["psm.format"], "voxelize": s["psm.voxelize"], "coverage": s["psm.coverage"],
                   "particles": particles.count,
                   "particles_alpha": s["particles.alpha"]}  # None: as the scene's emitters say
            for name, sel in (("cloud", ps.subset == "cloud"), ("receivers", ps.subset == "receivers"),
                              ("all", np.ones(len(ps.subset), bool))):
                for metric, value in error_metrics(t[sel], t_ref[sel]).items():
                    row[f"{name}_{metric}"] = value
            # the cloud's fully lit points (exact T > LIT) that the technique reads as shadowed (< DARK)
            lit = (ps.subset == "cloud") & (t_ref > LIT)
            row["cloud_lit_points"], row["cloud_lit_dark"] = int(lit.sum()), float((t[lit] < DARK).mean()) if lit.any() else 0.0
            rows.append(row)
    finally:
        if own_ctx:
            ctx.release()
    return rows


# Every technique at sizes a game would pick: the PSM at three sizes (optical-depth storage,
# its more accurate format), the external map, FOM at K = 1, 2, 4, 8 with and without the
# window, the moments in both precisions and with the lower bound (overestimation 0), all at
# 256²; then FOM and the moments at 64² and 128².
TECHNIQUE_RUNS = (
    *({"psm.mode": "psm", "psm.resolution": n, "psm.depth": n, "psm.format": "optical_depth"} for n in (64, 128, 256)),
    {"psm.mode": "psm", "psm.resolution": 256, "psm.depth": 256, "psm.format": "rgba8"},
    {"psm.mode": "external", "psm.resolution": 256},
    *({"psm.mode": "fom", "fom.resolution": 256, "fom.coefficients": k, "fom.window": w}
      for k in (1, 2, 4, 8) for w in ("none", "hanning")),
    {"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float32", "moments.bias": 5e-7},
    {"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float16", "moments.bias": 5e-5},
    {"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float32", "moments.bias": 5e-7,
     "moments.overestimation": 0.0},
    # The variants (8 power moments, 2 and 4 trigonometric ones, the quantization transform) at
    # the biases their tests use (tests/shadows/moments/test_moments_variants.py).
    *({"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float32", "moments.bias": bias,
       "moments.basis": basis, "moments.count": count}
      for basis, count, bias in (("power", 8, 5e-5), ("trigonometric", 4, 5e-5), ("trigonometric", 8, 5e-5))),
    *({"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float16", "moments.bias": bias,
       "moments.basis": basis, "moments.count": count}
      for basis, count, bias in (("power", 8, 5e-5), ("trigonometric", 4, 5e-5), ("trigonometric", 8, 5e-4))),
    {"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float16", "moments.bias": 5e-5,
     "moments.quantize": True},
    # Smaller maps: the 2D maps' memory is texels x channels, so at PSM-like budgets they can
    # spend it on resolution across the light or on terms along it.
    *({"psm.mode": "fom", "fom.resolution": n, "fom.coefficients": k, "fom.window": "none"}
      for n in (64, 128) for k in (4, 8)),
    *({"psm.mode": "moments", "moments.resolution": n, "moments.precision": p, "moments.bias": b}
      for n in (64, 128) for p, b in (("float32", 5e-7), ("float16", 5e-5))),
    *({"psm.mode": "moments", "moments.resolution": n, "moments.precision": "float32", "moments.bias": 5e-5,
       "moments.basis": basis, "moments.count": 8} for n in (64, 128) for basis in ("power", "trigonometric")),
)
# psm.map_accumulate=binned sums in 64-bit fixed point and rounds to the map's format once, where
# the raster splat blends in that format at every particle: its float16 maps, and one float32
# map (the same sums in another arithmetic) beside their raster twins above.
BINNED_FLOAT32 = {"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float32", "moments.bias": 5e-7}
TECHNIQUE_RUNS += tuple({**run, "psm.map_accumulate": "binned"} for run in TECHNIQUE_RUNS
                        if run == BINNED_FLOAT32 or run.get("moments.precision") == "float16")
TECHNIQUE_SCENES = ("dense", "sparse", "sheets", "layers", "thick")  # dense: the main scene
# thick (issue 36): the dense scene's file with these over the user's settings; 30,000 opaque
# particles, where FOM and the moments read fully lit points as shadowed
THICK = {"particles.count": 30_000, "particles.radius": 0.5, "particles.alpha": 0.99}
TECHNIQUE_SCENE_OVERRIDES = {"thick": THICK}


def technique_label(s) -> str:
    """A short name of a configuration's technique and its size (s: Settings or a dict)."""
    mode = s["psm.mode"]
    if mode == "psm":
        return f"psm {s['psm.resolution']}²x{s['psm.depth']} {s['psm.format']}"
    if mode == "external":
        return f"external {s['psm.resolution']}²"
    binned = " binned" if s.get("psm.map_accumulate") == "binned" else ""  # the 2D maps' compute sum
    if mode == "fom":
        return f"fom K={s['fom.coefficients']} {s['fom.window']} {s['fom.resolution']}²{binned}"
    if mode == "moments":
        over = s.get("moments.overestimation")
        bound = "" if over is None or over == 0.25 else f" over={over:g}"
        name = variant_label(s.get("moments.basis") or "power", s.get("moments.count") or 4, bool(s.get("moments.quantize")))
        return f"{name} {s['moments.precision']}{bound} {s['moments.resolution']}²{binned}"
    return mode


def technique_table(scenes: dict, base_settings: dict, runs=TECHNIQUE_RUNS, n_cloud: int = 2048,
                    grid: int = 40) -> list[dict]:
    """error_table of every run on every scene ({name: Scene}); ``base_settings`` ({name:
    Settings}) are each scene's settings with the user's layer; rows gain ``scene``."""
    ctx = create_headless_context()
    rows = []
    try:
        for name, scene in scenes.items():
            runs_here = []
            for overrides in runs:
                s = base_settings[name].copy()
                s.update(dict(overrides), where="accuracy techniques sweep")
                runs_here.append(s)
            for row in error_table(scene, runs_here, ctx=ctx, n_cloud=n_cloud, grid=grid):
                rows.append({"scene": name, **row})
    finally:
        ctx.release()
    return rows


def format_technique_table(rows: list[dict]) -> str:
    """Markdown: per scene and technique, memory and |T - T_ref| (cloud / receivers)."""
    out = ["| scene | technique | memory MiB | cloud RMSE | cloud p99 | cloud max | receivers RMSE | receivers max |",
           "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        mib = "" if r["memory_bytes"] is None else f"{r['memory_bytes'] / (1 << 20):.2f}"
        out.append(f"| {r['scene']} | {r['label']} | {mib} | {r['cloud_rmse']:.4f} | {r['cloud_p99']:.4f} | "
                   f"{r['cloud_max']:.4f} | {r['receivers_rmse']:.4f} | {r['receivers_max']:.4f} |")
    return "\n".join(out)


def format_technique_front(rows: list[dict]) -> str:
    """Markdown: a row per technique (the raster-summed maps; the binned ones have their own
    table), its memory on the dense scene and its cloud RMSE on every scene, sorted by memory
    (ties in TECHNIQUE_RUNS order); then the thick scene's fully lit points read dark."""
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    by = {(r["scene"], r["label"]): r for r in rows}
    labels = [r["label"] for r in rows if r["scene"] == scenes[0] and not r["label"].endswith(" binned")]
    labels.sort(key=lambda l: by[(scenes[0], l)]["memory_bytes"] or 0)
    thick = "thick" in scenes
    out = ["| technique | memory MiB | " + " | ".join(scenes) + (" | thick: lit, read dark |" if thick else " |"),
           "| --- | ---: |" + " ---: |" * (len(scenes) + thick)]
    for l in labels:
        mem = by[(scenes[0], l)]["memory_bytes"]
        cells = [f"{by[(sc, l)]['cloud_rmse']:.4f}" for sc in scenes]
        dark = [f"{by[('thick', l)]['cloud_lit_dark']:.1%}"] if thick else []
        out.append(f"| {l} | {'' if mem is None else f'{mem / (1 << 20):.2f}'} | " + " | ".join(cells + dark) + " |")
    return "\n".join(out)


# The ray plot's techniques: one of each, at the sizes of TECHNIQUE_RUNS.
RAY_RUNS = (
    {"psm.mode": "psm", "psm.resolution": 128, "psm.depth": 128, "psm.format": "optical_depth"},
    {"psm.mode": "fom", "fom.resolution": 256, "fom.coefficients": 2, "fom.window": "none"},
    {"psm.mode": "fom", "fom.resolution": 256, "fom.coefficients": 8, "fom.window": "none"},
    {"psm.mode": "fom", "fom.resolution": 256, "fom.coefficients": 8, "fom.window": "hanning"},
    {"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float32", "moments.bias": 5e-7},
    {"psm.mode": "moments", "moments.resolution": 256, "moments.precision": "float32", "moments.bias": 5e-5,
     "moments.count": 8},
)


def ray_profiles(scenes: dict, base_settings: dict, runs=RAY_RUNS, n: int = 160) -> dict:
    """{scene: (depth (n,), exact T (n,), {label: T (n,)})} along the light ray through the
    particle nearest the particles' mean position, from just before the particles' volume to just beyond it
    (depth 0..1 = the volume's near and far sides)."""
    ctx = create_headless_context()
    out = {}
    try:
        for name, scene in scenes.items():
            s0 = base_settings[name]
            particles, light = particles_at(scene, s0), light_direction(scene, s0)
            vol = fit_particles(particles, light)
            pos = particles.position.astype(np.float64)
            nearest = pos[np.argmin(((pos - pos.mean(axis=0)) ** 2).sum(axis=1))]  # a ray that meets particles
            uv = vol.to_volume(nearest[None])[0, :2]
            z = np.linspace(-0.05, 1.05, n)
            points = vol.to_world(np.stack([np.full(n, uv[0]), np.full(n, uv[1]), z], axis=1))
            exact = reference_transmittance(particles.position, particles.radius, particles.alpha, light, points)
            curves = {}
            for overrides in runs:
                s = s0.copy()
                s.update(dict(overrides), where="accuracy ray plot")
                curves[technique_label(s)] = sample_transmittance(ctx, scene, s, points)
            out[name] = (z, exact, curves)
    finally:
        ctx.release()
    return out
