"""The in-window ray plot (issue 15, item 1): the frame's particle-shadow transmittance along the
light ray through a picked pixel's world position, against the exact float64 reference.

The picked pixel (a click on the image while the section is open; the image centre until then)
gives a world point from the G-buffer (gbuffer.position, one texel read back). The light ray
through it crosses the technique's light-space volume (frame['psm.volume']) at fixed (u, v):
``ray_curve`` samples it at depths -0.05 .. 1.05 of the volume, the technique's curve through
its own GLSL particle_transmittance() on the GPU (app/shadows/sampling.py: the function the
receivers use, so the plot shows what the image shows), and the exact curve from
app/reference/transmittance.py over the frame's particles (their numpy reference: evaluated
only when the plot updates, never in a plain frame). The panel draws both with ImPlot and marks
the picked point's depth; it updates when the pixel or the settings change, and at most
UPDATE_PERIOD_S apart while "follow" is on (each update reads back from the GPU).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from imgui_bundle import imgui, implot

from app.reference.transmittance import reference_transmittance
from app.shadows.sampling import sample_points

UPDATE_PERIOD_S = 0.25
DEPTH_RANGE = (-0.05, 1.05)  # volume depth: a little in front of and beyond the particles


@dataclass
class RayCurve:
    """One light ray: ``distance`` (n,) world units along the light from the volume's near side,
    T of the technique and exact T at those points, and the picked point's distance."""

    pixel: tuple
    technique: str
    world: np.ndarray
    distance: np.ndarray
    technique_t: np.ndarray
    exact_t: np.ndarray
    picked_distance: float

    @property
    def max_error(self) -> float:
        return float(np.abs(self.technique_t - self.exact_t).max())


def world_at_pixel(frame, pixel) -> np.ndarray | None:
    """The opaque surface's world position at ``pixel`` (x, y from the bottom), or None (sky)."""
    tex = frame["gbuffer.position"]
    x, y = int(pixel[0]), int(pixel[1])
    if not (0 <= x < tex.width and 0 <= y < tex.height):
        raise ValueError(f"pixel {pixel} is outside the {tex.width}x{tex.height} image")
    fbo = frame.ctx.framebuffer([tex])
    try:
        v = np.frombuffer(fbo.read(viewport=(x, y, 1, 1), components=4, dtype="f4"), np.float32).astype(np.float64)
    finally:
        fbo.release()
    return v[:3] if v[3] > 0.5 else None  # w = 1 where the G-buffer drew a surface, 0 for sky


def ray_curve(source, pixel, n: int = 128) -> RayCurve | str:
    """The curve through ``pixel`` of the last frame of ``source`` (a Renderer), or a message
    saying why there is none (no particle shadow, sky at the pixel)."""
    frame = source.last_frame
    if frame is None:
        return "no frame rendered yet"
    mode = frame.settings["psm.mode"]
    if mode == "off" or frame.particles.count == 0 or "psm.volume" not in frame.resources:
        return f"psm.mode={mode}: no particle shadow to plot" if mode == "off" else "no particles in this frame"
    world = world_at_pixel(frame, pixel)
    if world is None:
        return f"pixel {tuple(pixel)} shows the sky: pick the ground or a box"
    vol = frame["psm.volume"]
    u, v, picked_z = vol.to_volume(world[None])[0]
    z = np.linspace(*DEPTH_RANGE, n)
    points = vol.to_world(np.stack([np.full(n, u), np.full(n, v), z], axis=1))
    technique_t = sample_points(source, points)
    p = frame.particles
    exact_t = reference_transmittance(p.position, p.radius, p.alpha, frame.light_dir, points)
    depth_extent = float(vol.extent[2])
    return RayCurve(tuple(pixel), mode, world, z * depth_extent, technique_t, exact_t, float(picked_z) * depth_extent)


class RayPlotPanel:
    """The section's state: the picked pixel, the last curve (or message), when to update."""

    def __init__(self):
        self.pixel: tuple | None = None  # None: the image centre
        self.follow = True
        self.open = False  # drawn open last frame: only then the viewer updates it
        self.start_open = False  # the section's state in a new window (a scripted session opens it)
        self.curve: RayCurve | str | None = None
        self._key = None
        self._updated_s = 0.0

    def pick(self, texel) -> None:
        if texel is not None:
            self.pixel = tuple(int(c) for c in texel)

    def target_pixel(self, size) -> tuple:
        return self.pixel if self.pixel is not None else (int(size[0]) // 2, int(size[1]) // 2)

    def update(self, renderer, now_s: float | None = None) -> bool:
        """Recompute the curve when open and the pixel or settings changed (or, following, after
        UPDATE_PERIOD_S); True when it did."""
        if not self.open or renderer.last_frame is None:
            return False
        now_s = time.perf_counter() if now_s is None else now_s
        settings = renderer.last_frame.settings
        pixel = self.target_pixel(settings["render.size"])
        key = (pixel, settings.copy())
        if key == self._key and not (self.follow and now_s - self._updated_s >= UPDATE_PERIOD_S):
            return False
        self._key, self._updated_s = key, now_s
        try:
            self.curve = ray_curve(renderer, pixel)
        except ValueError as exc:
            self.curve = str(exc)
        return True

    def draw(self, width: float) -> None:
        _, self.follow = imgui.checkbox("follow the frame", self.follow)
        imgui.same_line()
        if imgui.button("centre"):
            self.pixel = None
        imgui.text_disabled("click the image to pick a pixel")
        curve = self.curve
        if curve is None or isinstance(curve, str):
            imgui.text_wrapped(curve or "(updating)")
            return
        imgui.text_wrapped(f"pixel {curve.pixel}  world ({', '.join(f'{c:.2f}' for c in curve.world)})")
        imgui.text_wrapped(f"max |T - T_exact| {curve.max_error:.3f}")
        if implot.begin_plot("T along the light ray", imgui.ImVec2(width, 200)):
            implot.setup_axes("distance along the light (world units)", "T", implot.AxisFlags_.auto_fit,
                              implot.AxisFlags_.lock)
            implot.setup_axis_limits(implot.ImAxis_.y1, -0.02, 1.02, imgui.Cond_.always)
            implot.plot_line("exact (float64)", curve.distance, curve.exact_t)
            implot.plot_line(curve.technique, curve.distance, curve.technique_t)
            implot.plot_inf_lines("picked point", np.array([curve.picked_distance]))
            implot.end_plot()
