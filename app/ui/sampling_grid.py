"""The sampling-grid overlay of the debug view "sampling_grid": where SSAO's samples land.

For one chosen pixel it draws, over the displayed linear depth, the texels the kernel of each
mode fetches (full-res jittered, 2x2 and 4x4 interleaved, snapped to the layer grid), and for
one warp starting at that pixel the texels every sample index fetches, coloured by sample
index: the talk's picture of adjacent pixels fetching adjacent texels (interleaved) or
far-apart texels (jittered). The addresses come from app/ssao/kernel.py, the table the GPU
reads; beside them, the texture-cache hit rates of app/ssao/cache_model.py (modeled, not
measured), recomputed only when the pixel or the SSAO settings change, and shown only with a
fit of the model to a GPU's times that predicts (app/ssao/cache_fit.json), labelled with that
GPU; without one they are hidden (issue 14 item 4).

A warp is 8x4 pixels of the grid its draw runs over: adjacent full-res pixels for the
baseline, pixels N apart (one layer, one low-res draw) for NxN interleaving.
"""
from __future__ import annotations

import colorsys

import numpy as np
from imgui_bundle import imgui

from app.ssao.cache_fit import load_fit
from app.ssao.cache_model import MODEL_REGION_PX, modeled_hit_rates, modeled_stats
from app.ssao.kernel import INTERLEAVES, inside_image, sample_texels
from app.ssao.params import sample_orders

WARP = (8, 4)
MODE_NAMES = {1: "full-res jittered", 2: "2x2 interleaved", 4: "4x4 interleaved"}
# (r, g, b) of each mode's kernel marks; sample indices of the warp use a hue ramp instead.
MODE_COLORS = {1: (255, 255, 255), 2: (40, 230, 255), 4: (255, 70, 230)}
MODE_MARK_RADIUS_PX = {1: 4.5, 2: 3.0, 4: 2.0}
PIXEL_COLOR = (255, 230, 0)


def texel_to_screen(texels, texture_size, rect) -> np.ndarray:
    """Centres of full-res GL texels (x from the left column, y from the bottom row) on an image
    of the whole texture shown in ``rect`` = (x, y, w, h), UI coordinates (origin top-left, y down)."""
    t = np.asarray(texels, np.float64)
    tw, th = texture_size
    x0, y0, w, h = rect
    return np.stack([x0 + (t[..., 0] + 0.5) * w / tw, y0 + (th - t[..., 1] - 0.5) * h / th], axis=-1)


def screen_to_texel(pos, texture_size, rect) -> tuple[int, int] | None:
    """The texel under UI position ``pos`` (the inverse of texel_to_screen); None outside the image."""
    tw, th = texture_size
    x0, y0, w, h = rect
    if w <= 0 or h <= 0:
        return None
    tx = int(np.floor((pos[0] - x0) * tw / w))
    ty = th - 1 - int(np.floor((pos[1] - y0) * th / h))
    return (tx, ty) if 0 <= tx < tw and 0 <= ty < th else None


def _clip_region(x, y, w, h, size) -> tuple[int, int, int, int]:
    W, H = size
    w, h = min(w, W), min(h, H)
    return int(min(max(x, 0), W - w)), int(min(max(y, 0), H - h)), int(w), int(h)


def warp_pixels(px, py, interleave: int, size) -> np.ndarray:
    """(32, 2) full-res pixels of the warp starting at (px, py) in its mode's grid: 8x4 pixels N
    apart (one interleaved layer), moved back by whole grid steps where it would leave the image."""
    n = interleave
    W, H = size
    origin = []
    for p, extent, count in ((px, W, WARP[0]), (py, H, WARP[1])):
        over = p + n * (count - 1) - (extent - 1)
        if over > 0:
            p = max(p - n * -(-over // n), p % n)
        origin.append(p)
    j, i = np.mgrid[0:WARP[1], 0:WARP[0]]
    pixels = np.stack([origin[0] + n * i.ravel(), origin[1] + n * j.ravel()], axis=-1)
    return pixels[inside_image(pixels, size)]


def warp_region(px, py, interleave: int, size) -> tuple[int, int, int, int]:
    """Full-res region the cache model runs for the warp: 8x4 pixels of every layer's grid
    (8N x 4N full-res pixels, aligned to the layers), inside the image."""
    n = interleave
    x0, y0 = warp_pixels(px, py, n, size)[0]
    return _clip_region(x0 - x0 % n, y0 - y0 % n, WARP[0] * n, WARP[1] * n, size)


def model_region(px, py, size) -> tuple[int, int, int, int]:
    """The MODEL_REGION_PX square around the pixel, inside the image."""
    half = MODEL_REGION_PX // 2
    return _clip_region(px - half, py - half, MODEL_REGION_PX, MODEL_REGION_PX, size)


def _u32(rgb, alpha=255) -> int:
    return imgui.IM_COL32(int(rgb[0]), int(rgb[1]), int(rgb[2]), int(alpha))


def sample_color(index: int, samples: int) -> tuple[int, int, int]:
    r, g, b = colorsys.hsv_to_rgb(0.8 * index / max(samples - 1, 1), 0.9, 1.0)
    return int(r * 255), int(g * 255), int(b * 255)


class SamplingGrid:
    """The chosen pixel, the kernels and warp fetches it implies, and their modeled cache rates."""

    def __init__(self):
        self.pixel: tuple[int, int] | None = None  # GL texel; None: the image centre on the first frame
        self.warp_mode: int | None = None  # interleave whose warp is drawn; None: the current setting
        self.size = (1, 1)
        self.samples, self.radius_px, self.jitter_tile, self.interleave = 16, 0.0, 4, 1
        self.kernels: dict[int, np.ndarray] = {}  # mode -> (samples, 2) texels of the pixel
        self.warp: np.ndarray | None = None  # (pixels, samples, 2) texels of the drawn warp
        self.warp_origins: np.ndarray | None = None
        self.warp_rates: dict[int, float] = {}
        self.region_rates: dict[int, float] = {}
        self.orders = sample_orders("auto")
        self._model_key = None
        self.fit = load_fit()  # None: no fit that predicts, so no hit rates

    def pick(self, texel):
        if texel is not None:
            self.pixel = (int(texel[0]), int(texel[1]))

    def update(self, size, settings):
        """Kernels and warp of this frame's settings; the cache model only when its inputs changed."""
        self.size = tuple(size)
        w, h = self.size
        if self.pixel is None or not (0 <= self.pixel[0] < w and 0 <= self.pixel[1] < h):
            self.pixel = (w // 2, h // 2)
        self.samples, self.radius_px = int(settings["ssao.samples"]), float(settings["ssao.radius_px"])
        self.jitter_tile, self.interleave = int(settings["ssao.jitter_tile"]), int(settings["ssao.interleave"])
        self.orders = sample_orders(settings["ssao.sample_order"])
        px, py = self.pixel
        self.kernels = {n: self._texels(px, py, n) for n in INTERLEAVES}
        mode = self.warp_mode or self.interleave
        self.warp_origins = warp_pixels(px, py, mode, self.size)
        self.warp = np.stack([self._texels(x, y, mode) for x, y in self.warp_origins])
        key = (self.pixel, self.size, self.samples, self.radius_px, self.jitter_tile, tuple(self.orders.values()))
        if key != self._model_key and self.fit is not None:
            self._model_key = key
            cfg, tile = self.fit.config(), self.jitter_tile
            self.warp_rates = {n: modeled_stats(self.size, n, self.radius_px, self.samples,
                                                region=warp_region(px, py, n, self.size), cfg=cfg, jitter_tile=tile,
                                                order=self.orders[n]).hit_rate for n in INTERLEAVES}
            self.region_rates = modeled_hit_rates(self.size, self.radius_px, self.samples, cfg=cfg, jitter_tile=tile,
                                                  region=model_region(px, py, self.size), order=self.orders)

    def _texels(self, px, py, n):
        return sample_texels(int(px), int(py), n, self.radius_px, self.samples, self.size, self.jitter_tile,
                             self.orders[n])

    # -- drawing ----------------------------------------------------------------------------
    def draw(self, draw_list, rect):
        """Marks over the image of the whole texture shown in ``rect`` (UI coordinates)."""
        if self.warp is None:
            return
        x0, y0, w, h = rect
        draw_list.push_clip_rect(imgui.ImVec2(x0, y0), imgui.ImVec2(x0 + w, y0 + h), True)
        texel_px = w / self.size[0]
        half = max(texel_px * 0.5, 1.5)
        inside = inside_image(self.warp, self.size)
        centres = texel_to_screen(self.warp, self.size, rect)
        for s in range(self.samples):
            col = _u32(sample_color(s, self.samples), 230)
            for (cx, cy) in centres[:, s][inside[:, s]]:
                draw_list.add_rect_filled(imgui.ImVec2(cx - half, cy - half), imgui.ImVec2(cx + half, cy + half), col)
        for cx, cy in texel_to_screen(self.warp_origins, self.size, rect):
            draw_list.add_rect(imgui.ImVec2(cx - half - 1, cy - half - 1), imgui.ImVec2(cx + half + 1, cy + half + 1),
                               _u32(PIXEL_COLOR, 200))
        centre = texel_to_screen(self.pixel, self.size, rect)
        draw_list.add_circle(imgui.ImVec2(*centre), self.radius_px * texel_px, _u32((200, 200, 200), 140), 64)
        for n in INTERLEAVES:
            texels = self.kernels[n]
            for cx, cy in texel_to_screen(texels[inside_image(texels, self.size)], self.size, rect):
                if n == 1:
                    draw_list.add_circle(imgui.ImVec2(cx, cy), MODE_MARK_RADIUS_PX[n], _u32(MODE_COLORS[n]), 12, 1.5)
                else:
                    draw_list.add_circle_filled(imgui.ImVec2(cx, cy), MODE_MARK_RADIUS_PX[n], _u32(MODE_COLORS[n]))
        draw_list.add_rect(imgui.ImVec2(centre[0] - 4, centre[1] - 4), imgui.ImVec2(centre[0] + 4, centre[1] + 4),
                           _u32(PIXEL_COLOR), 0.0, 2.0)
        draw_list.pop_clip_rect()

    def draw_info(self):
        """The legend, the warp's mode and the modeled hit rates (ImGui widgets)."""
        if self.pixel is None:
            return
        imgui.text(f"pixel ({self.pixel[0]}, {self.pixel[1]}) of {self.size[0]}x{self.size[1]} (GL, y up); "
                   "click the image to move it")
        imgui.text(f"kernel: {self.samples} samples, radius {self.radius_px:g} px")
        for n in INTERLEAVES:
            imgui.text_colored(imgui.ImVec4(*(c / 255 for c in MODE_COLORS[n]), 1.0), "o")
            imgui.same_line()
            imgui.text(f"{MODE_NAMES[n]} kernel of the pixel")
        modes = list(INTERLEAVES)
        current = modes.index(self.warp_mode or self.interleave)
        changed, current = imgui.combo("warp fetches of", current, [MODE_NAMES[n] for n in modes])
        if changed:
            self.warp_mode = modes[current]
        imgui.text_disabled("colour = sample index (first red, last violet); yellow boxes = the warp's 8x4 pixels")
        imgui.separator()
        if self.fit is None:
            imgui.text_wrapped("texture-cache hit rates hidden: no fit of the cache model (app/ssao/cache_model.py) "
                               "to a GPU's measured AO times predicts them (psmlab bench --suite ssao writes "
                               "cache_fit.json; docs/benchmarks.md)")
            return
        imgui.text(f"texture-cache hit rate (modeled, not measured; {self.fit.label()})")
        if imgui.begin_table("modeled_hit_rates", 3, imgui.TableFlags_.borders_inner_h):
            for label in ("mode", "warp (modeled)", f"{MODEL_REGION_PX}x{MODEL_REGION_PX} (modeled)"):
                imgui.table_setup_column(label)
            imgui.table_headers_row()
            for n in INTERLEAVES:
                imgui.table_next_row()
                for text in (MODE_NAMES[n], f"{self.warp_rates[n]:.1%}", f"{self.region_rates[n]:.1%}"):
                    imgui.table_next_column()
                    imgui.text(text)
            imgui.end_table()
