"""A model of a GPU texture cache, run over the texel addresses SSAO fetches.

OpenGL exposes no hardware cache counters (the talk read ``tex0_cache_sector_queries`` and
``..._misses`` through NVIDIA PerfKit), so psmlab models the cache instead. Every figure this
module returns is *modeled*, not measured. The cache's size, ways and line (sector) size are
free parameters: app/bench/calibration.py fits them to a GPU's measured AO-step times, and a
fit that predicts is kept as app/ssao/cache_fit.json (app/ssao/cache_fit.py); without one, the
defaults below are a guess, and the UI hides the hit rates.

The region. A model run covers ``MODEL_REGION_PX`` x ``MODEL_REGION_PX`` full-res pixels at the
image centre (``centre_region``), the same in ``capture``, the bench, the calibration and the UI.

The model
---------
* **Lines over 2D tiles.** Textures are stored tiled: one cache line holds a
  ``line_texels = (8, 4)`` tile of 4-byte (R32F depth) texels = 128 bytes.
* **Set-associative, LRU.** Line (tx, ty) maps to set ``(tx mod gx) + gx * (ty mod gy)`` with
  ``set_grid = (gx, gy) = (8, 4)``: a 2D footprint of 8x4 lines touches every set once, the
  usual way a texture cache spreads a 2D neighbourhood. ``ways = 4``. So one cache holds
  32 sets x 4 ways x 128 B = 16 KiB, the size class of a per-SM L1 texture cache of the
  talk's era (Fermi: 12 KiB per SM; Kepler's is a few times that but shared by more lanes).
* **Queries.** A warp executes the sample loop in lock step: for sample index s, all its
  pixels fetch, then sample s+1 (the talk's picture of adjacent pixels fetching adjacent or
  far-apart texels). With ``coalesce=True`` (default, like a sector-query counter) the
  distinct lines one such lock step touches are one query each; with ``coalesce=False``
  every texel fetch is a query.
* **Schedule.** Pixels are grouped into warps of ``warp = (8, 4)`` pixels, warps into screen
  tiles of ``tile = (16, 16)`` pixels; tile (tx, ty) runs on SM ``(tx mod 4) + 4 (ty mod 2)``
  (``sm_grid = (4, 2)``: 8 SMs as on a GTX 680, a fixed screen interleave that does not depend
  on the region simulated), each SM with its own cache, running its tiles in raster order,
  then their warps, the samples and the lanes in that order. Interleaved rendering draws each of the n x n layers as its own
  low-resolution image, so its warps and tiles are laid out in the layer's grid and read the
  layer's own texture (``iDivUp(W, n) x iDivUp(H, n)`` texels).

The LRU simulation is vectorized over the independent sets (SM x set): one numpy step per
access *of the longest set*, after dropping re-uses of a set's most recent line (always hits).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np

from app.errors import PsmlabError
from app.ssao.kernel import JITTER_TILE

# The edge of the modeled region, full-res pixels: one value for every caller (issue 14 item 4).
MODEL_REGION_PX = 128


@dataclass(frozen=True)
class CacheConfig:
    line_texels: tuple[int, int] = (8, 4)
    bytes_per_texel: int = 4
    set_grid: tuple[int, int] = (8, 4)
    ways: int = 4
    coalesce: bool = True

    @property
    def sets(self) -> int:
        return self.set_grid[0] * self.set_grid[1]

    @property
    def line_bytes(self) -> int:
        return self.line_texels[0] * self.line_texels[1] * self.bytes_per_texel

    @property
    def capacity_bytes(self) -> int:
        return self.sets * self.ways * self.line_bytes

    def __post_init__(self):
        for name in ("line_texels", "set_grid"):
            v = getattr(self, name)
            if len(v) != 2 or min(v) < 1:
                raise PsmlabError(f"cache model: {name} = {v!r}: expected two positive integers")
        if self.ways < 1 or self.bytes_per_texel < 1:
            raise PsmlabError(f"cache model: ways = {self.ways}, bytes_per_texel = {self.bytes_per_texel}: expected >= 1")


@dataclass(frozen=True)
class Schedule:
    warp: tuple[int, int] = (8, 4)
    tile: tuple[int, int] = (16, 16)
    sm_grid: tuple[int, int] = (4, 2)  # tile (tx, ty) runs on SM (tx mod 4) + 4 (ty mod 2)

    def __post_init__(self):
        if min(self.warp) < 1 or min(self.sm_grid) < 1 or self.tile[0] % self.warp[0] or self.tile[1] % self.warp[1]:
            raise PsmlabError(f"cache model: schedule {self}: tiles must be whole numbers of warps, sm_grid >= 1")


@dataclass(frozen=True)
class CacheStats:
    queries: int
    hits: int

    @property
    def hit_rate(self) -> float:
        return self.hits / self.queries if self.queries else 0.0


# --- the LRU core -----------------------------------------------------------------------------

def simulate_lru(set_id: np.ndarray, tag: np.ndarray, ways: int) -> np.ndarray:
    """hits[i] of an access stream given in issue order.

    ``set_id[i]`` names the independent LRU set access i goes to (any integers: SM and set
    folded together), ``tag[i] >= 0`` the line it asks for. Each set is a list of at most
    ``ways`` lines, least recently used evicted first.
    """
    set_id = np.asarray(set_id, np.int64).ravel()
    tag = np.asarray(tag, np.int64).ravel()
    n = len(tag)
    hits = np.zeros(n, bool)
    if n == 0:
        return hits
    if tag.min() < 0:
        raise ValueError("tags must be >= 0")
    order = np.argsort(set_id, kind="stable")
    s, t = set_id[order], tag[order]
    # Re-asking a set for its most recent line always hits: drop those before the loop.
    repeat = np.zeros(n, bool)
    repeat[1:] = (s[1:] == s[:-1]) & (t[1:] == t[:-1])
    hits[order[repeat]] = True
    order, s, t = order[~repeat], s[~repeat], t[~repeat]

    new_set = np.r_[True, s[1:] != s[:-1]]
    starts = np.flatnonzero(new_set)
    row = np.cumsum(new_set) - 1
    col = np.arange(len(s)) - starts[row]
    lengths = np.diff(np.r_[starts, len(s)])
    # Longest sets first, so the sets still running at column c are a prefix of the rows.
    by_length = np.argsort(-lengths, kind="stable")
    rank = np.empty_like(by_length)
    rank[by_length] = np.arange(len(by_length))
    row = rank[row]
    lengths = lengths[by_length]
    n_rows, n_cols = len(lengths), int(lengths[0])
    grid = np.zeros((n_cols, n_rows), np.int64)
    grid[col, row] = t
    active = np.searchsorted(-lengths, -np.arange(1, n_cols + 1), side="right")  # rows with length > c

    lines = np.full((n_rows, ways), -1, np.int64)
    last_use = np.full((n_rows, ways), -1, np.int64)  # empty ways are the oldest
    hit_grid = np.zeros((n_cols, n_rows), bool)
    rows = np.arange(n_rows)
    for c in range(n_cols):
        k = active[c]
        cur = grid[c, :k]
        match = lines[:k] == cur[:, None]
        hit = match.any(axis=1)
        way = np.where(hit, match.argmax(axis=1), last_use[:k].argmin(axis=1))
        r = rows[:k]
        lines[r, way] = cur
        last_use[r, way] = c
        hit_grid[c, :k] = hit
    hits[order] = hit_grid[col, row]
    return hits


# --- texel fetches -> cache queries ---------------------------------------------------------

def line_of(x, y, layer, texture_size, cfg: CacheConfig):
    """(line id, set index) of texels (x, y) of layer ``layer`` (inside the texture)."""
    w, h = texture_size
    x, y = np.asarray(x, np.int64), np.asarray(y, np.int64)
    lw, lh = cfg.line_texels
    tx, ty = x // lw, y // lh
    lines_x, lines_y = -(-w // lw), -(-h // lh)
    line = (np.asarray(layer, np.int64) * lines_y + ty) * lines_x + tx
    gx, gy = cfg.set_grid
    return line, (tx % gx) + gx * (ty % gy)


def stats_of_trace(x, y, layer, step, sm, texture_size, cfg: CacheConfig = CacheConfig()) -> CacheStats:
    """Run fetches given in issue order. ``step`` groups the fetches of one lock step (one
    warp, one sample index), ``sm`` picks the cache; one entry per fetch, arrays or scalars.
    Fetches outside the texture are skipped, as the shader skips them."""
    x, y, layer, step, sm = (a.ravel() for a in np.broadcast_arrays(*(np.asarray(v, np.int64)
                                                                      for v in (x, y, layer, step, sm))))
    w, h = texture_size
    fetched = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    x, y, layer, step, sm = x[fetched], y[fetched], layer[fetched], step[fetched], sm[fetched]
    line, set_index = line_of(x, y, layer, texture_size, cfg)
    if cfg.coalesce and len(line):
        # One query per distinct line of a lock step; steps keep their issue order.
        key = step * (int(line.max()) + 1) + line
        _, first = np.unique(key, return_index=True)
        first.sort()
        line, set_index, sm = line[first], set_index[first], sm[first]
    hits = simulate_lru(sm * cfg.sets + set_index, line, cfg.ways)
    return CacheStats(int(len(hits)), int(hits.sum()))


# --- the SSAO schedule ----------------------------------------------------------------------

Kernel = Callable[..., tuple[np.ndarray, np.ndarray]]


def ssao_texels(px, py, interleave: int, radius_px: float, samples: int, size, jitter_tile: int = JITTER_TILE,
                order: str = "spiral"):
    """The texels the SSAO shader fetches, for arrays of full-res pixels: two (pixels, samples)
    arrays in the grid the pass samples (full-res for interleave 1, the pixel's layer for 2 and
    4). Samples the shader skips (outside the image) are -1.

    The same table lookup as app.ssao.kernel.sample_texels / sample_texels_in_layer, done
    for many pixels at once: the table is what the GPU reads, with its jitter tile
    (ssao.jitter_tile) and sample order (ssao.sample_order)."""
    from app.ssao.kernel import Kernel, inside_image, jitter_cell, layer_of

    px, py = np.asarray(px, np.int64), np.asarray(py, np.int64)
    n = interleave
    k = Kernel.for_mode(samples, radius_px, n, jitter_tile, order)
    table = k.offset_table().astype(np.int64)
    if n == 1:
        row = jitter_cell(px, py, k.tile)
    else:
        layer = layer_of(px, py, n)[0]
        row = np.array([k.cell_of_layer(i) for i in range(n * n)])[layer]
    grid_x = (px // n)[:, None] + table[row, :, 0]
    grid_y = (py // n)[:, None] + table[row, :, 1]
    full = np.stack([grid_x * n + (px % n)[:, None], grid_y * n + (py % n)[:, None]], axis=-1)
    skipped = ~inside_image(full, size)
    grid_x[skipped] = -1
    grid_y[skipped] = -1
    return grid_x, grid_y


def _kernel_texels(kernel: Kernel, px, py, interleave, radius_px, samples, size):
    """The kernel's texel coordinates as two (pixels, samples) integer arrays."""
    out = kernel(px, py, interleave, radius_px, samples, size)
    if isinstance(out, tuple) and len(out) == 2:
        tx, ty = (np.asarray(a) for a in out)
    else:
        arr = np.asarray(out)
        tx, ty = arr[..., 0], arr[..., 1]
    shape = (len(px), samples)
    return np.rint(tx).astype(np.int64).reshape(shape), np.rint(ty).astype(np.int64).reshape(shape)


def interleaved_trace(size, interleave: int, radius_px: float, samples: int, region, kernel: Kernel | None = None,
                      schedule: Schedule = Schedule(), jitter_tile: int = JITTER_TILE, order: str = "spiral"):
    """Fetches of the pixels of ``region`` = (x0, y0, w, h) full-res pixels, in GPU issue order.
    ``jitter_tile`` and ``order`` pick the table of the default kernel (``ssao_texels``).

    Returns (x, y, layer, step, sm) per fetch and the texture size the coordinates index.
    """
    kernel = kernel or functools.partial(ssao_texels, jitter_tile=jitter_tile, order=order)
    W, H = size
    n = interleave
    x0, y0, rw, rh = _check_region(region, size)
    layer_size = (-(-W // n), -(-H // n))
    wx, wy = schedule.warp
    tw, th = schedule.tile
    parts = []
    warp_base = 0
    for layer in range(n * n):
        ox, oy = layer % n, layer // n
        # Pixels of this layer inside the region, in the layer's own grid.
        lx = np.arange(-(-(x0 - ox) // n), (x0 + rw - 1 - ox) // n + 1)
        ly = np.arange(-(-(y0 - oy) // n), (y0 + rh - 1 - oy) // n + 1)
        if len(lx) == 0 or len(ly) == 0:
            continue
        gx, gy = np.meshgrid(lx, ly)
        gx, gy = gx.ravel(), gy.ravel()
        px, py = gx * n + ox, gy * n + oy
        tex_x, tex_y = _kernel_texels(kernel, px, py, n, radius_px, samples, size)
        # Warps and tiles are counted from the draw's origin (the layer grid's 0, 0).
        tiles_x = -(-layer_size[0] // tw)
        tile = (gy // th) * tiles_x + gx // tw
        warps_x = tw // wx
        warp_in_tile = ((gy % th) // wy) * warps_x + (gx % tw) // wx
        lane = (gy % wy) * wx + gx % wx
        warp_key = tile * (warps_x * (th // wy)) + warp_in_tile
        warp_rank = np.unique(warp_key, return_inverse=True)[1]
        sx, sy = schedule.sm_grid
        sm = (gx // tw) % sx + sx * ((gy // th) % sy)
        step = (warp_base + warp_rank[:, None]) * samples + np.arange(samples)[None, :]
        issue = step * (wx * wy) + lane[:, None]
        parts.append((issue.ravel(), tex_x.ravel(), tex_y.ravel(), np.full(tex_x.size, layer),
                      step.ravel(), np.repeat(sm, samples)))
        warp_base += int(warp_rank.max()) + 1
    issue, x, y, layer, step, sm = (np.concatenate(a) for a in zip(*parts))
    order = np.argsort(issue, kind="stable")
    return (x[order], y[order], layer[order], step[order], sm[order]), layer_size


def centre_region(size, edge_px: int = MODEL_REGION_PX) -> tuple[int, int, int, int]:
    """(x0, y0, w, h): the modeled region, ``edge_px`` square at the image centre (clipped to it)."""
    W, H = size
    rw, rh = min(edge_px, W), min(edge_px, H)
    return (W - rw) // 2, (H - rh) // 2, rw, rh


def _check_region(region, size):
    W, H = size
    if region is None:
        return centre_region(size)
    x0, y0, rw, rh = (int(v) for v in region)
    if rw < 1 or rh < 1 or x0 < 0 or y0 < 0 or x0 + rw > W or y0 + rh > H:
        raise PsmlabError(f"cache model: region {tuple(region)} is not inside the {W}x{H} screen")
    return x0, y0, rw, rh


def modeled_hit_rates(size=(1920, 1200), radius_px: float = 128.0, samples: int = 16, region=None,
                      cfg: CacheConfig = CacheConfig(), schedule: Schedule = Schedule(),
                      kernel: Kernel | None = None, interleaves=(1, 2, 4), jitter_tile: int = JITTER_TILE,
                      order: str | dict = "spiral") -> dict[int, float]:
    """Modeled texture-cache hit rate of SSAO's depth fetches for each interleave factor.

    ``region`` = (x0, y0, w, h) in full-res pixels (default: ``centre_region``);
    ``kernel(px, py, interleave, radius_px, samples, size)`` returns the texels of arrays of
    pixels in the grid each pass samples; it defaults to ``ssao_texels``, the real shader's,
    with ``jitter_tile`` and ``order`` (one for all, or {interleave: order}: ``sample_orders``).
    """
    return {n: modeled_stats(size, n, radius_px, samples, region, cfg, schedule, kernel, jitter_tile,
                             order[n] if isinstance(order, dict) else order).hit_rate
            for n in interleaves}


def modeled_stats(size, interleave, radius_px, samples, region=None, cfg: CacheConfig = CacheConfig(),
                  schedule: Schedule = Schedule(), kernel: Kernel | None = None, jitter_tile: int = JITTER_TILE,
                  order: str = "spiral") -> CacheStats:
    (x, y, layer, step, sm), tex_size = interleaved_trace(size, interleave, radius_px, samples, region, kernel, schedule,
                                                          jitter_tile, order)
    return stats_of_trace(x, y, layer, step, sm, tex_size, cfg)


def main(argv=None) -> int:
    """``python -m app.ssao.cache_model [--size WxH] [--radius-px R] [--samples S]``: the
    modeled hit rates (a table for the README); the talk measured 38% -> 67% at 1920x1200."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m app.ssao.cache_model", description=main.__doc__)
    p.add_argument("--size", default="1920x1200")
    p.add_argument("--radius-px", type=float, default=128.0)
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--per-texel", action="store_true", help="count every texel fetch, not distinct lines per lock step")
    args = p.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    cfg = CacheConfig(coalesce=not args.per_texel)
    rates = modeled_hit_rates(size, args.radius_px, args.samples, cfg=cfg)
    print(f"modeled texture-cache hit rate, {size[0]}x{size[1]}, radius {args.radius_px:g} px, {args.samples} samples, "
          f"{cfg.capacity_bytes // 1024} KiB {cfg.ways}-way, {cfg.line_texels[0]}x{cfg.line_texels[1]}-texel lines "
          "(the unfitted default cache, a guess: app/bench/calibration.py fits it to a GPU):")
    for n, rate in rates.items():
        print(f"  {'full-res jittered' if n == 1 else f'{n}x{n} interleaved':>18}: {rate:6.1%} (modeled)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
