"""Exact particle transmittance (float64 brute force), the documented point set, the error
metrics and the error table's format: numpy only, shared by every particle-shadow technique
(app/shadows/sampling.py samples a technique on the GPU at the same points; app/shadows/accuracy.py
builds the error table).

The model is the renderer's (app/scene.py): particle i is a disc of radius r_i centred at p_i
facing the light, of opacity alpha_i * (1 - q)^2 at q = (d / r_i)^2, d the distance from the
centre within the disc. The light ray through a point x (direction l, the way light travels)
crosses that disc before reaching x when (p_i - x) . l < 0, at distance d = |(x - p_i) - ((x -
p_i) . l) l|. The transmittance at x is the product of (1 - alpha_i (1 - q)^2) over those
discs with q < 1. That is what the PSM discretizes, so |T_psm - T_ref| is its whole error.

Point set (``reference_points``, seeded, documented so anyone can rebuild it):
  cloud      n_cloud points: centres of randomly chosen particles plus a uniform offset in a
             ball of twice their radius (inside the cloud, where self-shadowing is read);
  receivers  a grid x grid lattice on the ground (y = 0) over the cloud's shadow footprint
             (the PSM volume's corners projected along the light onto y = 0, clipped to the
             ground), plus a grid_box x grid_box lattice on the top face of every box.
Metrics: RMSE, 99th percentile and max of |T_psm - T_ref|, per subset and over all points.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.math3d import light_basis
from app.shadows.psm.volume import fit_particles

CHUNK_PAIRS = 1 << 22  # point x particle pairs per numpy chunk (~32 MiB per float64 array)
POINT_SEED = 20130325  # the talk's GDC date


def reference_transmittance(position, radius, alpha, light_dir, points) -> np.ndarray:
    """(M,) float64 exact transmittance at world ``points`` (M,3)."""
    basis = light_basis(light_dir)
    l = basis[2]
    pos = np.asarray(position, np.float64).reshape(-1, 3)
    r = np.asarray(radius, np.float64).reshape(-1)
    a = np.asarray(alpha, np.float64).reshape(-1)
    x = np.asarray(points, np.float64).reshape(-1, 3)
    out_log = np.zeros(len(x))
    keep = a > 0
    pos, r, a = pos[keep], r[keep], a[keep]
    if len(pos) == 0 or len(x) == 0:
        return np.exp(out_log)
    # Light-space coordinates: across the light (2D) and along it.
    p_across, p_along = pos @ basis[:2].T, pos @ l
    x_across, x_along = x @ basis[:2].T, x @ l
    inv_r2 = 1.0 / (r * r)
    step = max(1, CHUNK_PAIRS // max(len(pos), 1))
    with np.errstate(divide="ignore"):
        for i0 in range(0, len(x), step):
            xa = x_across[i0:i0 + step]
            d2 = ((xa[:, None, 0] - p_across[None, :, 0]) ** 2 + (xa[:, None, 1] - p_across[None, :, 1]) ** 2)
            q = d2 * inv_r2[None, :]
            before = p_along[None, :] < x_along[i0:i0 + step, None]
            k = np.clip(1.0 - q, 0.0, None)
            opacity = np.where(before, a[None, :] * k * k, 0.0)
            out_log[i0:i0 + step] = np.log1p(-opacity).sum(axis=1)  # log1p(-1) = -inf -> T = 0
    return np.exp(out_log)


# --- the point set ------------------------------------------------------------------------

@dataclass
class PointSet:
    points: np.ndarray  # (M,3) float64 world
    subset: np.ndarray  # (M,) str: "cloud" | "receivers"


def reference_points(scene, particles, light_dir, n_cloud: int = 2048, grid: int = 40, grid_box: int = 8,
                     seed: int = POINT_SEED) -> PointSet:
    """The documented point set (see the module doc)."""
    rng = np.random.default_rng(seed)
    pts, tags = [], []
    if particles.count:
        idx = rng.integers(0, particles.count, n_cloud)
        v = rng.normal(size=(n_cloud, 3))
        v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
        offset = v * (rng.random((n_cloud, 1)) ** (1 / 3)) * 2.0 * particles.radius[idx, None]
        pts.append(particles.position[idx].astype(np.float64) + offset)
        tags += ["cloud"] * n_cloud
    ground = _ground_footprint(scene, particles, light_dir, fit_particles)
    if ground is not None:
        (x0, z0), (x1, z1) = ground
        gx, gz = np.meshgrid(np.linspace(x0, x1, grid), np.linspace(z0, z1, grid))
        pts.append(np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], axis=1))
        tags += ["receivers"] * gx.size
    for b in scene.boxes:
        c, h = np.asarray(b.center, np.float64), np.asarray(b.size, np.float64) / 2
        u = (np.arange(grid_box) + 0.5) / grid_box * 2 - 1
        bx, bz = np.meshgrid(c[0] + u * h[0], c[2] + u * h[2])
        pts.append(np.stack([bx.ravel(), np.full(bx.size, c[1] + h[1]), bz.ravel()], axis=1))
        tags += ["receivers"] * bx.size
    points = np.concatenate(pts) if pts else np.zeros((0, 3))
    return PointSet(points, np.array(tags, dtype=object))


def _ground_footprint(scene, particles, light_dir, fit):
    l = np.asarray(light_dir, np.float64)
    half = scene.ground_size / 2
    if particles.count == 0:
        return None
    if abs(l[1]) < 1e-3:  # grazing light: no finite footprint, take the whole ground
        return (-half, -half), (half, half)
    vol = fit(particles, l)
    corners = vol.to_world(np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], np.float64))
    t = -corners[:, 1] / l[1]  # along the light to y = 0
    hit = corners + t[:, None] * l
    lo = np.clip(hit[:, [0, 2]].min(axis=0), -half, half)
    hi = np.clip(hit[:, [0, 2]].max(axis=0), -half, half)
    return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))


def error_metrics(t_psm, t_ref) -> dict:
    e = np.abs(np.asarray(t_psm, np.float64) - np.asarray(t_ref, np.float64))
    if e.size == 0:
        return {"rmse": 0.0, "p99": 0.0, "max": 0.0, "n": 0}
    return {"rmse": float(np.sqrt(np.mean(e * e))), "p99": float(np.percentile(e, 99)), "max": float(e.max()), "n": int(e.size)}


def format_error_table(rows: list[dict]) -> str:
    """Markdown: |T_psm - T_ref| per resolution and format (cloud / receivers)."""
    alpha = any(r.get("particles_alpha") is not None for r in rows)
    voxelize = len({r.get("voxelize") for r in rows if r["mode"] == "psm"}) > 1  # psm.voxelize, where rows differ
    out = ["| PSM | format |" + (" particles.alpha |" if alpha else "") + (" psm.voxelize |" if voxelize else "")
           + " cloud RMSE | cloud p99 | cloud max | receivers RMSE | receivers p99 | receivers max |",
           "| --- | --- |" + (" --- |" if alpha else "") + (" --- |" if voxelize else "") + " --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        size = f"{r['resolution']}²x{r['depth']}" if r["mode"] == "psm" else f"{r['mode']} {r['resolution']}²"
        a = f" {r['particles_alpha'] if r.get('particles_alpha') is not None else 'scene'} |" if alpha else ""
        a += f" {r.get('voxelize') if r['mode'] == 'psm' else '—'} |" if voxelize else ""
        out.append(f"| {size} | {r['format']} |{a} {r['cloud_rmse']:.4f} | {r['cloud_p99']:.4f} | {r['cloud_max']:.4f} | "
                   f"{r['receivers_rmse']:.4f} | {r['receivers_p99']:.4f} | {r['receivers_max']:.4f} |")
    return "\n".join(out)
