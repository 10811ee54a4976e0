"""The extremes table (``psmlab accuracy --suite extremes``, issue 36): every technique and PSM
format against the exact float64 reference (app/reference/transmittance.py) on the default
scene pushed to five extremes, small enough for llvmpipe in a few minutes:

  faint      particles.alpha = 0.001: alpha * falloff below half an 8-bit step everywhere
  sub-texel  100,000 particles of radius 0.01 (a tenth of a 64² texel)
  thick      30,000 particles of radius 0.5 and alpha 0.99
  grazing    light 1.1 degrees above the horizon
  pole       light straight down (the light basis' pole)

Cells: cloud RMSE / max |T - T_ref| over the documented cloud points (self-shadowing, where the
techniques differ; "(!)" where a T is not finite or outside [0, 1]); the sub-texel cloud's mean
signed error; "lit, read dark": the share of the thick cloud's points the exact T calls fully lit
(T_ref > 0.99) that the technique reads below 0.5, of how many."""
from __future__ import annotations

import numpy as np

from app.gpu.context import create_headless_context
from app.reference.transmittance import error_metrics, reference_points, reference_transmittance
from app.scene import light_direction, particles_at
from app.shadows.accuracy import DARK, LIT, THICK
from app.shadows.sampling import sample_transmittance

EXTREMES = {
    "faint": {"particles.alpha": 0.001},
    "sub-texel": {"particles.count": 100_000, "particles.radius": 0.01},
    "thick": THICK,
    "grazing": {"light.direction": (1.0, -0.02, 0.3)},
    "pole": {"light.direction": (0.0, -1.0, 0.0)},
}
PSM = {"psm.mode": "psm", "psm.resolution": 64, "psm.depth": 64}
EXTREME_RUNS = (
    ("psm 64³ rgba8 compute", {**PSM, "psm.format": "rgba8", "psm.voxelize": "compute"}),
    ("psm 64³ rgba8 binned", {**PSM, "psm.format": "rgba8", "psm.voxelize": "binned"}),
    ("psm 64³ rgba8 raster (the talk's)", {**PSM, "psm.format": "rgba8", "psm.voxelize": "raster"}),
    ("psm 64³ optical_depth compute", {**PSM, "psm.format": "optical_depth", "psm.voxelize": "compute"}),
    ("psm 64³ optical_depth raster", {**PSM, "psm.format": "optical_depth", "psm.voxelize": "raster"}),
    ("external 64²", {"psm.mode": "external", "psm.resolution": 64}),
    ("fom K=4 none 64²", {"psm.mode": "fom", "fom.resolution": 64, "fom.coefficients": 4, "fom.window": "none"}),
    ("moments4 float32 64²", {"psm.mode": "moments", "moments.resolution": 64, "moments.precision": "float32",
                              "moments.bias": 5e-7}),
    ("moments4 float16 64²", {"psm.mode": "moments", "moments.resolution": 64, "moments.precision": "float16",
                              "moments.bias": 5e-5}),
    ("moments4 q float16 64²", {"psm.mode": "moments", "moments.resolution": 64, "moments.precision": "float16",
                                "moments.bias": 5e-5, "moments.quantize": True}),
)


def extremes_table(scene, base_settings, runs=EXTREME_RUNS, extremes=EXTREMES, n_cloud: int = 2048,
                   ctx=None) -> list[dict]:
    """One row per (extreme, run): cloud rmse / p99 / max, and on every extreme the share of
    fully lit points (T_ref > LIT) read below DARK. Without ``ctx``, on a headless context of
    its own (a caller with a context passes it: a second context made and released in the same
    process leaves the first one's GL calls failing on llvmpipe)."""
    own_ctx = ctx is None
    if own_ctx:
        ctx = create_headless_context()
    rows = []
    try:
        for name, overrides in extremes.items():
            s0 = base_settings.copy()
            s0.update(dict(overrides), where=f"accuracy extremes ({name})")
            particles, light = particles_at(scene, s0), light_direction(scene, s0)
            ps = reference_points(scene, particles, light, n_cloud=n_cloud, grid=2)
            points = ps.points[ps.subset == "cloud"]
            t_ref = reference_transmittance(particles.position, particles.radius, particles.alpha, light, points)
            lit = t_ref > LIT
            for label, run in runs:
                s = s0.copy()
                s.update(dict(run), where=f"accuracy extremes ({label})")
                t = sample_transmittance(ctx, scene, s, points)
                row = {"extreme": name, "label": label, "lit_points": int(lit.sum()), "points": len(points),
                       "bias": float((t - t_ref).mean()),
                       "lit_dark": float((t[lit] < DARK).mean()) if lit.any() else 0.0,
                       "finite": bool(np.isfinite(t).all() and (t >= 0).all() and (t <= 1).all())}
                row.update(error_metrics(t, t_ref))
                rows.append(row)
    finally:
        if own_ctx:
            ctx.release()
    return rows


def format_extremes_table(rows: list[dict]) -> str:
    """Markdown: a row per technique, a column per extreme (cloud RMSE / max), and the thick
    cloud's fully lit points read dark."""
    names = list(dict.fromkeys(r["extreme"] for r in rows))
    labels = list(dict.fromkeys(r["label"] for r in rows))
    by = {(r["extreme"], r["label"]): r for r in rows}
    out = ["| technique | " + " | ".join(names) + " | sub-texel: mean T - T_ref | thick: lit, read dark |",
           "| --- |" + " ---: |" * (len(names) + 2)]
    for label in labels:
        cells = [f"{by[(n, label)]['rmse']:.4f} / {by[(n, label)]['max']:.2f}" + ("" if by[(n, label)]["finite"] else " (!)")
                 for n in names]
        thick, sub = by.get(("thick", label)), by.get(("sub-texel", label))
        dark = "" if thick is None else f"{thick['lit_dark']:.1%} of {thick['lit_points']}"
        bias = "" if sub is None else f"{sub['bias']:+.4f}"
        out.append(f"| {label} | " + " | ".join(cells) + f" | {bias} | {dark} |")
    return "\n".join(out)
