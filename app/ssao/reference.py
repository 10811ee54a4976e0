"""Reference AO and the error of each SSAO mode against it.

The reference is the same estimator (shaders/ssao/ao.glsl) run full-res by the baseline entry
point with a one-cell, unjittered kernel of many samples (app/ssao/kernel.py Kernel.reference_kernel,
256 by default): no jitter, no snapping beyond the pixel grid. Errors are taken over the pixels
that have a surface (sky is AO = 1 in every mode and would only dilute the numbers); a third
figure keeps only the pixels the reference finds occluded (AO < OCCLUDED_BELOW), where the
open ground, 1 in every mode, does not dilute it either.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from app.ssao.kernel import REFERENCE_SAMPLES
from app.ssao.params import SsaoParams
from app.ssao.passes import SsaoPass

DEFAULT_RADII_PX = (4, 8, 16, 32, 64, 128)
OCCLUDED_BELOW = 0.98


def read_ao(frame) -> np.ndarray:
    """The frame's AO buffer as float32 (H, W), top row first; all ones when SSAO did not run."""
    tex = frame["ao"]
    w, h = frame.size
    if tuple(tex.size) != (w, h):  # the renderer's 1x1 neutral AO
        return np.ones((h, w), np.float32)
    return texture_to_array(tex)


def texture_to_array(tex) -> np.ndarray:
    """A float texture as float32, top row first: (H, W) for one component, else (H, W, C)."""
    w, h = tex.size
    dtype = {"f2": np.float16, "f4": np.float32}[tex.dtype]
    shape = (h, w) if tex.components == 1 else (h, w, tex.components)
    return np.frombuffer(tex.read(), dtype).reshape(shape)[::-1].astype(np.float32)


def surface_mask(frame) -> np.ndarray:
    """(H, W) bool, top row first: pixels with a surface (linear depth > 0 and before far)."""
    depth = texture_to_array(frame["gbuffer.linear_depth"])
    return (depth > 0) & (depth < frame.camera.far)


def reference_ao(ssao_pass, frame, radius_px: float, samples: int = REFERENCE_SAMPLES,
                 intensity: float = 1.0) -> np.ndarray:
    """Reference AO of the frame's G-buffer, float32 (H, W) top row first."""
    params = SsaoParams(interleave=1, radius_px=radius_px, samples=samples, intensity=intensity, reference=True)
    return texture_to_array(ssao_pass.run(frame, params, timed=False))


@dataclass(frozen=True)
class AoError:
    radius_px: float
    interleave: int
    path: str
    mean_abs: float
    p99_abs: float
    mean_abs_occluded: float  # over the pixels with reference AO < OCCLUDED_BELOW


def ao_errors(ao: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """(mean absolute error, 99th percentile of the absolute error) over ``mask``."""
    d = np.abs(ao[mask] - ref[mask]).astype(np.float64)
    if d.size == 0:
        return 0.0, 0.0
    return float(d.mean()), float(np.percentile(d, 99))


def ao_error_table(renderer, radii=DEFAULT_RADII_PX, interleaves=(1, 2, 4), paths=("raster",),
                   samples: int = 16, ref_samples: int = REFERENCE_SAMPLES, jitter_tile: int = 4) -> list[AoError]:
    """Error of each mode against the reference, per radius, for the renderer's scene, camera
    and size. Renders one frame for the G-buffer, then runs SSAO (blur off) on it per mode."""
    frame = renderer.render()
    mask = surface_mask(frame)
    intensity = float(renderer.settings["ssao.intensity"])
    ssao = SsaoPass(renderer.ctx, renderer.shaders)
    rows = []
    try:
        for radius in radii:
            ref = reference_ao(ssao, frame, radius, ref_samples, intensity)
            base = SsaoParams(radius_px=float(radius), samples=samples, intensity=intensity, blur=False,
                              jitter_tile=jitter_tile)
            for n in interleaves:
                for path in paths:
                    ao = texture_to_array(ssao.run(frame, replace(base, interleave=n, path=path), timed=False))
                    occluded = mask & (ref < OCCLUDED_BELOW)
                    rows.append(AoError(float(radius), n, path, *ao_errors(ao, ref, mask),
                                        ao_errors(ao, ref, occluded)[0]))
    finally:
        ssao.release()
    return rows


def error_table_markdown(rows: list[AoError]) -> str:
    """Radius down, mode across: 'mean / p99 / mean where occluded' of |AO - reference|."""
    modes = list(dict.fromkeys((r.interleave, r.path) for r in rows))
    head = "| radius (px) | " + " | ".join(f"{'full-res' if n == 1 else f'{n}x{n}'} {p}" for n, p in modes) + " |"
    lines = [head, "| --- |" + " --- |" * len(modes)]
    for radius in dict.fromkeys(r.radius_px for r in rows):
        cells = {(r.interleave, r.path): r for r in rows if r.radius_px == radius}
        lines.append(f"| {radius:g} | " + " | ".join(
            f"{cells[m].mean_abs:.4f} / {cells[m].p99_abs:.3f} / {cells[m].mean_abs_occluded:.3f}" for m in modes) + " |")
    return "\n".join(lines)
