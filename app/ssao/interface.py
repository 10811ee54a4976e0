"""What the SSAO shaders and Python share, written once: constants, the per-run uniform block
and the layouts of the data the shaders read.

``CONSTANTS`` reaches GLSL as ``#include "gen/ssao/constants.glsl"`` (work-group edge, the
u_layer_cell capacity, the layer-buffer pitch alignment, and every texture unit, image unit,
storage-buffer and uniform-block binding of shaders/ssao/); ``RUN_BLOCK`` as
``#include "gen/ssao/run_block.glsl"``: the std140 block ``SsaoRun`` of everything that is
fixed for one SSAO run (one ``SsaoPass.run``), written when it changes and bound once per run.
What differs per draw of one program is the draw's number (the raster deinterleave's and AO
step's layers: common/fullscreen.vert's v_draw); the blur's two directions are two programs
(a define each).
"""
from __future__ import annotations

import functools

import numpy as np

from app.gpu.interface import GlslConstants, UniformBlock
from app.ssao.kernel import Kernel, layer_size

CONSTANTS = GlslConstants("ssao/constants.glsl", {
    # Compute work-group edge in grid texels (ssao/ao_main.glsl, ssao/image_entry.glsl), and the
    # layer texels per tile edge of the deinterleave and interleave (ssao/layer_tile.glsl)
    "SSAO_GROUP": 8,
    # Capacity of u_layer_cell: the layers of the largest interleave (4x4)
    "SSAO_MAX_LAYERS": 16,
    # Floats per row of a layer in the depth-layer buffer are a multiple of this (rows on
    # 128-byte lines, ssao/layer_buffer.glsl)
    "SSAO_LAYER_PITCH_ALIGN": 32,
    # Texture units
    "SSAO_U_DEPTH": 0, "SSAO_U_NORMAL": 1, "SSAO_U_DEPTH_LAYERS": 2, "SSAO_U_AO_LAYERS": 3, "SSAO_U_AO_IN": 4,
    "SSAO_U_NORMAL_LAYERS": 5,
    # Image units: every compute step's output (u_out, u_layers), and the deinterleave's second
    # output, the normal layers (u_normal_layers)
    "SSAO_I_OUT": 0, "SSAO_I_NORMALS": 1,
    # Storage buffers: the offset table (SsaoKernel, ssao/ao.glsl) and the deinterleaved depth
    # of ssao.layer_fetch=buffer (SsaoDepthLayers, ssao/layer_buffer.glsl)
    "SSAO_B_KERNEL": 0, "SSAO_B_DEPTH_LAYERS": 1,
    # Uniform block SsaoRun (SSAO owns uniform-block bindings 0..3)
    "SSAO_BLOCK_RUN": 0,
}, doc="app/ssao/interface.py CONSTANTS")

GROUP = CONSTANTS["SSAO_GROUP"]
MAX_LAYERS = CONSTANTS["SSAO_MAX_LAYERS"]
LAYER_PITCH_ALIGN = CONSTANTS["SSAO_LAYER_PITCH_ALIGN"]
U_DEPTH, U_NORMAL = CONSTANTS["SSAO_U_DEPTH"], CONSTANTS["SSAO_U_NORMAL"]
U_DEPTH_LAYERS, U_AO_LAYERS, U_AO_IN = (CONSTANTS[k] for k in ("SSAO_U_DEPTH_LAYERS", "SSAO_U_AO_LAYERS", "SSAO_U_AO_IN"))
I_OUT, I_NORMALS = CONSTANTS["SSAO_I_OUT"], CONSTANTS["SSAO_I_NORMALS"]
U_NORMAL_LAYERS = CONSTANTS["SSAO_U_NORMAL_LAYERS"]
B_KERNEL, B_DEPTH_LAYERS = CONSTANTS["SSAO_B_KERNEL"], CONSTANTS["SSAO_B_DEPTH_LAYERS"]

# std140 pads every element of an int array to 16 bytes: u_layer_cell is MAX_LAYERS ints as
# ivec4s (layer k is u_layer_cell[k / 4][k % 4]), a quarter of the size.
RUN_BLOCK = UniformBlock("ssao/run_block.glsl", "SsaoRun", binding=CONSTANTS["SSAO_BLOCK_RUN"], fields=(
    ("u_view", "mat4"),
    ("u_size", "ivec2"),          # full-res W, H
    ("u_grid_size", "ivec2"),     # the AO compute step's grid: the layer size, or the full size
    ("u_inv_proj", "vec2"),       # (1 / P[0][0], 1 / P[1][1])
    ("u_grid", "int"),            # N: 1 full-res, 2 or 4 interleaved
    ("u_kernel_cells", "int"),    # rows of the offset table: jitter cells (T*T, 1 for the reference)
    ("u_samples", "int"),
    ("u_tile", "int"),            # baseline: the jitter tile T; a pixel's cell is (x % T) + T * (y % T)
    ("u_radius_px", "float"),
    ("u_far", "float"),
    ("u_intensity", "float"),
    ("u_layer_pitch", "int"),     # layer buffer: floats per row of a layer (0 without it)
    ("u_layer_rows", "int"),      # layer buffer: rows per layer, iDivUp(H, N) (0 without it)
    ("u_layer_cell", f"ivec4[{MAX_LAYERS // 4}]"),  # interleaved: layer k's cell (Kernel.cell_of_layer)
))


@functools.lru_cache(maxsize=16)
def layer_cells(kernel: Kernel) -> np.ndarray:
    """u_layer_cell: each interleaved layer's offset-table row (fixed per kernel; built once,
    not every frame), MAX_LAYERS entries."""
    n = kernel.interleave
    cells = np.zeros(MAX_LAYERS, np.int32)
    cells[:n * n] = [kernel.cell_of_layer(k) for k in range(n * n)]
    cells.setflags(write=False)
    return cells


def kernel_entries(kernel: Kernel) -> np.ndarray:
    """The offset table as the shaders read it (SsaoSample in shaders/ssao/ao.glsl):
    (samples, cells, 4) int32, sample-major; per entry the offset (x, y) as int32, then as
    float32 bits (exact: offsets are small integers)."""
    offsets = np.asarray(kernel.offset_table(), np.int32).transpose(1, 0, 2)  # (samples, cells, 2)
    entries = np.empty((*offsets.shape[:2], 4), np.int32)
    entries[..., :2] = offsets
    entries[..., 2:] = offsets.astype(np.float32).view(np.int32)
    return entries


def layer_buffer_layout(size, n: int) -> tuple[int, int]:
    """(pitch, rows) of one layer in the depth-layer buffer, in floats: layer k's texel (x, y)
    is float (k * rows + y) * pitch + x (ssao_layer_index in shaders/ssao/layer_buffer.glsl)."""
    lw, lh = layer_size(size, n)
    return -(-lw // LAYER_PITCH_ALIGN) * LAYER_PITCH_ALIGN, lh


@functools.lru_cache(maxsize=16)
def kernel_cells(kernel: Kernel) -> int:
    """Rows of the kernel's offset table (its jitter cells), made once per kernel, not every frame."""
    return len(kernel.cells)


def run_values(camera, size, kernel: Kernel, intensity: float, layer_buffer: bool) -> dict:
    """The SsaoRun block of one run: the frame's camera and size, the kernel, and whether the
    depth layers go through the storage buffer."""
    n = kernel.interleave
    proj = camera.proj
    pitch, rows = layer_buffer_layout(size, n) if layer_buffer else (0, 0)
    return {
        "u_view": camera.view, "u_size": tuple(size),
        "u_grid_size": layer_size(size, n) if n > 1 else tuple(size),
        "u_inv_proj": (1.0 / float(proj[0, 0]), 1.0 / float(proj[1, 1])),
        "u_grid": n, "u_kernel_cells": kernel_cells(kernel), "u_samples": kernel.samples, "u_tile": kernel.tile,
        "u_radius_px": kernel.radius_px, "u_far": float(camera.far), "u_intensity": float(intensity),
        "u_layer_pitch": pitch, "u_layer_rows": rows,
        "u_layer_cell": layer_cells(kernel).reshape(-1, 4),
    }
