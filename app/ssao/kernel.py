"""The SSAO sampling kernel: jitter table, sample offsets and the texels every mode fetches.

This module is the one source of the kernel. The GPU does not recompute it: ``offset_table``
is uploaded as a small storage buffer (sample-major, see ``kernel_entries`` in
app/ssao/interface.py) and the shaders add its integer offsets to the pixel (shaders/ssao/ao.glsl). So the addresses here *are* the GPU's addresses,
bit for bit, for the texture-cache model and the UI's sampling-grid view.

Kernel. Sample i of S (Vogel spiral on the unit disk, rotated and shifted per jitter cell):
    t = (i + radial_offset) / S,  r = sqrt(t)  (uniform density over the disk's area)
    angle = rotation + i * GOLDEN_ANGLE
    offset_px = radius_px * r * (cos angle, sin angle)      (full-res pixels, float64)

Jitter. A 4x4 tile of (rotation, radial_offset): rotation = 2*pi*B[y][x]/16 and
radial_offset = (B[x][y] + 0.5)/16 with B the 4x4 Bayer matrix. Every 2x2 block of a Bayer
matrix holds the values {0, 4, 8, 12} + c, so the tile's top-left 2x2 block is itself a good
2x2 tile (rotations a quarter turn apart, radial offsets a quarter apart). A jitter tile of T
(2 or 4) uses cells (x % T, y % T) of the table; pixel (x, y) gets cell (x % T) + T * (y % T).

Modes and snapping (the talk: "sample coords are snapped to the layer's grid aligned with
kernel center"):
    interleave 1 (baseline): texel = pixel + round(offset_px)
    interleave N (2, 4):     texel = pixel + N * round(offset_px / N)
with round(x) = floor(x + 0.5). Pixel (x, y) lives in layer (x % N) + N * (y % N) at layer
coordinates (x // N, y // N); its N-snapped samples stay in that layer, at layer coordinates
(x // N, y // N) + round(offset_px / N).

What is exact between baseline and interleaved. The jitter tile T of an interleaved run must
divide N so that each layer sees one jitter cell (a constant per draw): layer (a, b) uses
cell (a % T, b % T), exactly the baseline's cell at every pixel the layer holds. With N = 4
that holds for T = 4 (the talk's 4x4 jitter texture) and T = 2; with N = 2 only for T = 2,
so interleave 2 always runs with a 2x2 tile (``effective_tile``); the setting ssao.jitter_tile
picks T for the baseline and for 4x4. A baseline run with the same tile then uses the same
rotation and radial offset at every pixel; the only difference left
is the snapping (round to the N-grid instead of the pixel grid): at most N/2 px per axis per
sample, which matters for small kernels and not for large ones.

Sample order (ssao.sample_order). The table's samples of a cell may be reordered: spiral (the
index i above, inner samples first), rows (by the snapped offset's y, then x) or angle (by the
snapped offset's angle around the centre). The same samples in another order: the AO changes
only by the rounding of its sum; what changes is which texels a warp fetches one after another
(the texture cache's view of the loop), which the bench measures (issue 14).

Coordinates are GL texel coordinates: x from the left column, y from the bottom row (as
texelFetch and gl_FragCoord). Samples outside [0, W) x [0, H) are not fetched: the shader skips
them and they do not count in the average.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.errors import SettingsError

JITTER_TILE = 4
JITTER_TILES = (2, 4)
INTERLEAVES = (1, 2, 4)
SAMPLE_ORDERS = ("spiral", "rows", "angle")
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
REFERENCE_SAMPLES = 256
# The reference kernel: one unjittered cell (rotation 0, radial offset in the middle).
REFERENCE_CELL = (0.0, 0.5)

BAYER4 = np.array([[0, 8, 2, 10],
                   [12, 4, 14, 6],
                   [3, 11, 1, 9],
                   [15, 7, 13, 5]], dtype=np.int64)


def jitter_table() -> np.ndarray:
    """(4, 4, 2) float64 indexed [y % 4, x % 4] -> (rotation_rad, radial_offset in [0, 1))."""
    rotation = 2.0 * math.pi * BAYER4 / 16.0
    radial = (BAYER4.T + 0.5) / 16.0
    return np.stack([rotation, radial], axis=-1)


def effective_tile(interleave: int, jitter_tile: int = JITTER_TILE) -> int:
    """The jitter tile a mode runs with: interleave 2 needs a tile dividing 2 (see module doc)."""
    _check_choice("ssao.interleave", interleave, INTERLEAVES)
    _check_choice("ssao.jitter_tile", jitter_tile, JITTER_TILES)
    return 2 if interleave == 2 else jitter_tile


def jitter_cell(px, py, tile: int):
    """Row of the offset table for pixel (px, py) under a jitter tile: (x % T) + T * (y % T)."""
    return (np.asarray(px) % tile) + tile * (np.asarray(py) % tile)


def layer_of(px, py, interleave: int):
    """(layer index, layer x, layer y) of full-res pixel (px, py)."""
    n = interleave
    return (px % n) + n * (py % n), px // n, py // n


def layer_size(size, interleave: int) -> tuple[int, int]:
    """iDivUp(W, N) x iDivUp(H, N): the talk's deinterleaved texture size."""
    w, h = size
    return (-(-w // interleave), -(-h // interleave))


def unit_offsets(samples: int, rotation: float, radial_offset: float) -> np.ndarray:
    """(samples, 2) float64 offsets on the unit disk for one jitter cell."""
    i = np.arange(samples, dtype=np.float64)
    r = np.sqrt((i + radial_offset) / samples)
    angle = rotation + i * GOLDEN_ANGLE
    return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=-1)


def _round(x: np.ndarray) -> np.ndarray:
    return np.floor(x + 0.5).astype(np.int32)


@dataclass(frozen=True)
class Kernel:
    """Everything that fixes the sample addresses of a mode."""

    samples: int
    radius_px: float
    interleave: int = 1
    tile: int = JITTER_TILE  # the effective jitter tile (1 for the reference)
    reference: bool = False
    order: str = "spiral"  # SAMPLE_ORDERS: the order of each cell's samples in the table

    @classmethod
    def for_mode(cls, samples: int, radius_px: float, interleave: int, jitter_tile: int = JITTER_TILE,
                 order: str = "spiral") -> "Kernel":
        _check_choice("ssao.sample_order", order, SAMPLE_ORDERS)
        return cls(int(samples), float(radius_px), interleave, effective_tile(interleave, jitter_tile), order=order)

    @classmethod
    def reference_kernel(cls, radius_px: float, samples: int = REFERENCE_SAMPLES) -> "Kernel":
        return cls(int(samples), float(radius_px), 1, 1, reference=True)

    @property
    def cells(self) -> np.ndarray:
        """(tile*tile, 2) (rotation, radial_offset) per offset-table row."""
        if self.reference:
            return np.array([REFERENCE_CELL], np.float64)
        t = jitter_table()
        return np.array([t[cy, cx] for cy in range(self.tile) for cx in range(self.tile)])

    def offset_table(self) -> np.ndarray:
        """(tile*tile, samples, 2) int32 sample offsets in the grid's texels (the layer's grid
        for interleave N, full-res pixels for 1). This array is what the GPU reads."""
        n = self.interleave
        rows = [unit_offsets(self.samples, rot, rad) * self.radius_px for rot, rad in self.cells]
        table = _round(np.stack(rows) / n)
        if self.order == "spiral":
            return table
        if self.order == "rows":
            keys = table[..., 1].astype(np.int64) * (1 << 20) + table[..., 0]
        else:  # angle
            keys = np.arctan2(table[..., 1], table[..., 0])
        order = np.argsort(keys, axis=1, kind="stable")
        return np.take_along_axis(table, order[..., None], axis=1)

    def cell_of_layer(self, layer: int) -> int:
        """Offset-table row of interleaved layer k = a + N*b: cell (a % T, b % T)."""
        a, b = layer % self.interleave, layer // self.interleave
        return int(jitter_cell(a, b, self.tile))


def sample_texels(px: int, py: int, interleave: int, radius_px: float, samples: int, size,
                  jitter_tile: int = JITTER_TILE, order: str = "spiral") -> np.ndarray:
    """(samples, 2) int32 full-res texel coordinates that pixel (px, py) samples in a mode, in
    the table's sample order.

    Entries outside the image are not fetched (see ``inside_image``)."""
    k = Kernel.for_mode(samples, radius_px, interleave, jitter_tile, order)
    return kernel_texels(k, px, py, size)


def kernel_texels(kernel: Kernel, px: int, py: int, size) -> np.ndarray:
    w, h = size
    if not (0 <= px < w and 0 <= py < h):
        raise ValueError(f"pixel ({px}, {py}) is outside the {w}x{h} image")
    table = kernel.offset_table()
    if kernel.interleave == 1:
        row = int(jitter_cell(px, py, kernel.tile)) if not kernel.reference else 0
    else:
        row = kernel.cell_of_layer(int(layer_of(px, py, kernel.interleave)[0]))
    return np.array([px, py], np.int32) + kernel.interleave * table[row]


def sample_texels_in_layer(px: int, py: int, interleave: int, radius_px: float, samples: int, size,
                           jitter_tile: int = JITTER_TILE) -> tuple[int, np.ndarray]:
    """(layer index, (samples, 2) int32 coordinates in that layer's own iDivUp grid) for an
    interleaved mode (interleave 2 or 4)."""
    if interleave == 1:
        raise ValueError("sample_texels_in_layer needs interleave 2 or 4")
    full = sample_texels(px, py, interleave, radius_px, samples, size, jitter_tile)
    layer, _, _ = layer_of(px, py, interleave)
    return int(layer), full // interleave  # exact: full - (px % N) is a multiple of N


def inside_image(texels: np.ndarray, size) -> np.ndarray:
    """Mask of texels inside [0, W) x [0, H): the samples the shader fetches and counts."""
    w, h = size
    t = np.asarray(texels)
    return (t[..., 0] >= 0) & (t[..., 0] < w) & (t[..., 1] >= 0) & (t[..., 1] < h)


def _check_choice(key, value, allowed):
    if value not in allowed:
        raise SettingsError(f"setting '{key}' = {value!r} is not allowed: expected {' | '.join(map(str, allowed))}")
