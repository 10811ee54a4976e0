"""The error of the off-screen particle paths (app/passes/particles_offscreen.py) against the
full-res draw (issue 16 item 3), measured on the final 8-bit image.

Coverage is known by rendering the same frame without particles: a pixel is covered where the
full-res image differs from it (alpha > 0 that shows in 8 bits). Over the covered pixels each
path reports the mean |difference| (the largest of the three channels, in 1/255), its p99 and
the share of pixels off by more than 2/255, and the same over the covered depth-edge pixels:
those whose low-res tile (factor x factor full-res pixels, as the GPU tiles them from the
bottom-left corner) holds opaque view depths spread by more than PARTICLES_EDGE_RELATIVE of
the nearest (sky counts as the far plane), computed here in numpy from the read-back depth.
Paths are (particles.resolution, particles.edge_refine, particles.blend); the reference's quads
are the geometry shader's (particles.expand = geometry) and its self-shadow is fetched per pixel
(psm.fetch = pixel) whatever the frame's settings say, so the vertex-pulled quads and the
per-particle fetch (the talk's saving: one fetch a particle) are paths measured against it.

``FullResParticles`` is the reference inside a frame, for the particles.diff debug view: the
frame's composite and the full-res raster particle draw re-run by pass instances of its own into
its own HDR image, untimed, while the view is shown.
"""
from __future__ import annotations

import contextlib
import dataclasses

import moderngl
import numpy as np

from app.gpu.state import NEUTRAL
from app.passes.composite import CompositePass
from app.passes.particles import ParticlesPass
from app.passes.particles_offscreen import PARTICLES_EDGE_RELATIVE, RESOLUTION_FACTORS
from app.settings import SCHEMA_BY_KEY

OFF_BY = 2.0  # the issue's threshold, in 1/255
REFERENCE = {"particles.resolution": "full", "particles.blend": "raster", "particles.expand": "geometry",
             "psm.fetch": "pixel"}
# (particles.resolution, particles.edge_refine, particles.blend[, particles.expand[, psm.fetch[,
# psm.fetch_grid]]]); the rest are the reference's (geometry, pixel) and the default grid where not given.
REST_DEFAULTS = (REFERENCE["particles.expand"], REFERENCE["psm.fetch"], SCHEMA_BY_KEY["psm.fetch_grid"].default)
PATHS = (("full", False, "raster"), ("full", False, "raster", "vertex"),
         *(("full", False, "raster", "geometry", "vertex", g) for g in SCHEMA_BY_KEY["psm.fetch_grid"].choices),
         ("full", False, "raster", "geometry", "particle"), ("full", False, "tiled"),
         ("half", False, "raster"), ("half", True, "raster"), ("quarter", False, "raster"), ("quarter", True, "raster"),
         ("half", True, "tiled"))


def is_reference(values) -> bool:
    """Whether settings (a Settings, or a results document's dict of them) draw the reference
    particles; a key a document lacks (written before the key existed) counts as the reference's."""
    values = values.as_dict() if hasattr(values, "as_dict") else values
    return all(values.get(k, v) == v for k, v in REFERENCE.items())


def depth_edge_mask(linear_depth: np.ndarray, far: float, factor: int) -> np.ndarray:
    """(H, W) bool, top row first: pixels whose tile's opaque depths spread by more than
    PARTICLES_EDGE_RELATIVE of the tile's nearest (linear_depth top row first, 0 = sky)."""
    z = np.where(linear_depth > 0, linear_depth, far).astype(np.float64)[::-1]  # bottom row first, as GL
    h, w = z.shape
    th, tw = -(-h // factor), -(-w // factor)
    lo = np.full((th * factor, tw * factor), np.inf)
    hi = np.full((th * factor, tw * factor), -np.inf)
    lo[:h, :w] = z
    hi[:h, :w] = z
    tmin = lo.reshape(th, factor, tw, factor).min(axis=(1, 3))
    tmax = hi.reshape(th, factor, tw, factor).max(axis=(1, 3))
    edge = (tmax - tmin) > PARTICLES_EDGE_RELATIVE * tmin
    return np.repeat(np.repeat(edge, factor, 0), factor, 1)[:h, :w][::-1]


def error_stats(diff: np.ndarray) -> dict:
    """mean, p99 and share off by > OFF_BY of |difference| values (1/255)."""
    if diff.size == 0:
        return {"mean": float("nan"), "p99": float("nan"), "off": float("nan"), "pixels": 0}
    return {"mean": float(diff.mean()), "p99": float(np.percentile(diff, 99)),
            "off": float((diff > OFF_BY).mean()), "pixels": int(diff.size)}


def frame_depth(frame) -> tuple[np.ndarray, float]:
    """(the frame's opaque view depth, top row first, 0 = sky; the camera's far plane)."""
    from app.ssao.reference import texture_to_array

    return texture_to_array(frame["gbuffer.linear_depth"]), float(frame.camera.far)


def render_image(ctx, scene, settings, overrides: dict):
    """(final RGB as float64 top row first, linear depth, camera far) of one headless frame."""
    from app.capture import render_headless

    s = settings.copy()
    s.update(overrides)
    renderer, frame = render_headless(ctx, scene, s)
    try:
        return (renderer.read_color()[..., :3].astype(np.float64), *frame_depth(frame))
    finally:
        renderer.release()


def particle_errors(ctx, scene, settings, paths=PATHS) -> list[dict]:
    """One row per (particles.resolution, particles.edge_refine, particles.blend) path: the
    errors against the full-res raster draw over the covered pixels and over the covered
    depth-edge pixels."""
    full, depth, far = render_image(ctx, scene, settings, REFERENCE)
    bare, _, _ = render_image(ctx, scene, settings, {"particles.count": 0})
    rows = []
    for resolution, refine, blend, *rest in paths:
        expand, fetch, grid = (*rest, *REST_DEFAULTS[len(rest):])
        path = {"particles.resolution": resolution, "particles.edge_refine": refine, "particles.blend": blend,
                "particles.expand": expand, "psm.fetch": fetch, "psm.fetch_grid": grid}
        img = full if is_reference({**settings.as_dict(), **path}) else render_image(ctx, scene, settings, path)[0]
        rows.append({"resolution": resolution, "edge_refine": refine, "blend": blend, "expand": expand, "fetch": fetch,
                     "fetch_grid": grid, **compare_images(img, full, bare, depth, far, RESOLUTION_FACTORS[resolution])})
    return rows


def path_name(row) -> str:
    """'half + edge refine, tiled' for a row of particle_errors (or a bench row's settings)."""
    name = row["resolution"] + (" + edge refine" if row["edge_refine"] and row["resolution"] != "full" else "")
    name += ", tiled" if row.get("blend", "raster") == "tiled" else ""
    name += ", vertex quads" if row.get("expand", "geometry") == "vertex" else ""
    fetch = row.get("fetch", "pixel")
    if fetch == "vertex":
        grid = row.get("fetch_grid", SCHEMA_BY_KEY["psm.fetch_grid"].default)
        return name + f", shadow per vertex ({grid}x{grid})"
    return name + (", shadow per particle" if fetch == "particle" else "")


class _Untimed:
    """The reference's steps are not the frame's: no timer scope."""

    @staticmethod
    def scope(name):
        return contextlib.nullcontext()


class FullResParticles:
    """The frame's image with the full-res raster particles (the reference), from pass
    instances of its own: the composite into its own HDR image, then the particles on it."""

    def __init__(self, ctx, shaders):
        self.ctx = ctx
        self.passes = (CompositePass(ctx, shaders), ParticlesPass(ctx, shaders))

    def render(self, frame):
        """The reference HDR texture of ``frame`` (valid until the next call)."""
        settings = frame.settings.copy()
        settings.update(REFERENCE, where="the particles.diff reference")
        own = dataclasses.replace(frame, settings=settings, resources=dict(frame.resources), stats={},
                                  timers=_Untimed())
        for p in self.passes:
            if p.needed(own):
                p.state.apply(self.ctx)
                p.execute(own)
        NEUTRAL.apply(self.ctx)
        hdr = own["hdr"]
        hdr.filter = (moderngl.NEAREST, moderngl.NEAREST)  # compared texel for texel (the view's own sampler is nearest)
        return hdr

    def release(self):
        for p in self.passes:
            p.release()


def compare_images(img, full, bare, depth, far: float, factor: int) -> dict:
    """The errors of ``img`` against ``full`` (final RGB, 0..255) over the pixels where ``full``
    differs from ``bare`` (the frame without particles), over their depth-edge pixels and elsewhere."""
    covered = np.abs(full - bare).max(axis=2) > 0
    diff = np.abs(img - full).max(axis=2)
    edges = depth_edge_mask(depth, far, factor) & covered
    return {"covered": int(covered.sum()), "all": error_stats(diff[covered]), "edges": error_stats(diff[edges]),
            "elsewhere": error_stats(diff[covered & ~edges])}


def format_particle_errors(rows, size) -> str:
    w, h = size
    n = rows[0]["covered"] if rows else 0
    out = [f"particles.resolution / particles.blend against the full-res raster draw, final image (1/255, max over RGB), over the "
           f"{n} pixels particles cover at {w}x{h}; edges: covered pixels of a depth-edge tile",
           "", "| path | mean | p99 | > 2/255 | edge pixels | edge mean | edge p99 | edge > 2/255 | mean elsewhere |",
           "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        a, e, o = r["all"], r["edges"], r["elsewhere"]
        name = path_name(r)
        edge = (f"{e['mean']:.2f} | {e['p99']:.1f} | {e['off']:.1%}" if e["pixels"] else "— | — | —")
        out.append(f"| {name} | {a['mean']:.2f} | {a['p99']:.1f} | {a['off']:.1%} | {e['pixels']} | {edge} | {o['mean']:.2f} |")
    return "\n".join(out) + "\n"
