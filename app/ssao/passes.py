"""SSAO on a large, sparse, jittered kernel, as the talk's Part 2: full-res jittered baseline
(ssao.interleave=1) or NxN interleaved rendering (2, 4), by fragment shaders (the talk) or
compute shaders (ssao.path=compute), with an optional depth-aware blur.

Interleaved steps, each GPU-timed:
  ssao.deinterleave  depth -> N*N-layer R32F array of iDivUp(W,N) x iDivUp(H,N)
                     (raster: 4x4 = 2 draws of 8 MRTs, 2x2 = 1 draw of 4; compute: one
                     dispatch, a shared-memory transpose per tile; compute with
                     ssao.layer_fetch=buffer: the same texels into a storage buffer instead)
  ssao.ao            raster: one jitter-free draw per layer, the layer's jitter a constant;
                     compute: one dispatch over all layers (layer = work group z), the depth
                     by texelFetch of the array or (buffer) by storage-buffer loads
  ssao.interleave    raster: one draw, one texture-array fetch per pixel; compute: one
                     dispatch, the transpose back
  ssao.blur          two separable depth-aware passes (ssao.blur)
The baseline is the single step ssao.ao (plus the blur). All paths share shaders/ssao/ao.glsl;
SSAO_COMPUTE and SSAO_INTERLEAVED select entry points of the same files. The sample offsets
come from app/ssao/kernel.py as a small storage buffer, so every path (and the Python
mirror) uses the same addresses.

Writes frame["ao"] (R16F, render.size, 1 = unoccluded) and, when interleaved, the debug arrays
frame["ssao.depth_layers"] (not with compute + ssao.layer_fetch=buffer: the layers are then in
the storage buffer only, as a second copy would add a full write of them to the timed step)
and frame["ssao.ao_layers"].
"""
from __future__ import annotations

import functools

from contextlib import nullcontext
from dataclasses import dataclass

import moderngl
import numpy as np

from app.errors import GpuError
from app.gpu.glext import attach_layers
from app.frame import Frame, Pass, Resources
from app.gpu.state import NEUTRAL, fullscreen_triangle
from app.gpu.uniforms import write_uniform
from app.ssao.kernel import Kernel, layer_size

MAX_SIZE = (7680, 4320)
MAX_MRT = 8
# Compute work-group edge in grid texels: local_size of shaders/ssao/ao_main.glsl and
# image_entry.glsl, and the layer texels per tile edge of shaders/ssao/layer_tile.glsl.
GROUP = 8

# Texture units
U_DEPTH, U_NORMAL, U_DEPTH_LAYERS, U_AO_LAYERS, U_AO_IN = range(5)
# Storage-buffer bindings: the offset table (SsaoKernel in shaders/ssao/ao.glsl) and the
# deinterleaved depth of ssao.layer_fetch=buffer (SsaoDepthLayers in shaders/ssao/layer_buffer.glsl)
B_KERNEL, B_DEPTH_LAYERS = 0, 1
# Floats per row of a layer in that buffer are a multiple of this (rows on 128-byte lines)
LAYER_PITCH_ALIGN = 32
# Uniform array u_layer_cell of shaders/ssao/ao_main.glsl
MAX_LAYERS = 16


@dataclass(frozen=True)
class SsaoParams:
    """What one SSAO run computes; the pass builds it from the settings, the reference by hand."""

    interleave: int = 4
    path: str = "raster"
    radius_px: float = 128.0
    samples: int = 16
    intensity: float = 1.0
    blur: bool = False
    jitter_tile: int = 4
    reference: bool = False  # full-res, unjittered, ``samples`` may go to 256
    layer_fetch: str = "texture"  # interleaved compute: how the AO step reads the depth layers
    fused_interleave: bool = False  # interleaved compute: the AO step writes full-res AO (no STEP 3)

    @classmethod
    def from_settings(cls, s) -> "SsaoParams":
        return cls(int(s["ssao.interleave"]), s["ssao.path"], float(s["ssao.radius_px"]), int(s["ssao.samples"]),
                   float(s["ssao.intensity"]), bool(s["ssao.blur"]), int(s["ssao.jitter_tile"]),
                   layer_fetch=s["ssao.layer_fetch"], fused_interleave=bool(s["ssao.fused_interleave"]))

    @property
    def fused(self) -> bool:
        """Interleaved compute with the interleave folded into the AO step's stores."""
        return self.path == "compute" and self.interleave > 1 and self.fused_interleave

    @property
    def layer_buffer(self) -> bool:
        """The depth layers go through the storage buffer: interleaved compute with
        layer_fetch = buffer (the raster path and the full-res baseline read textures; the
        baseline's per-pixel jitter scatters a warp's loads, so it has nothing to coalesce)."""
        return self.path == "compute" and self.interleave > 1 and self.layer_fetch == "buffer"

    def kernel(self) -> Kernel:
        if self.reference:
            return Kernel.reference_kernel(self.radius_px, self.samples)
        return Kernel.for_mode(self.samples, self.radius_px, self.interleave, self.jitter_tile)


# glMemoryBarrier bits after a compute step's imageStores. The next SSAO step reads them by
# texelFetch only; the pass's outputs (ao and the debug layer arrays) go on to texture fetches
# (composite, debug views), read-backs (captures, tests), framebuffer blits and image loads.
BARRIER_NEXT_STEP = moderngl.TEXTURE_FETCH_BARRIER_BIT
# After the deinterleave into the layer buffer: the AO step reads it by storage-buffer loads.
BARRIER_LAYER_BUFFER = moderngl.SHADER_STORAGE_BARRIER_BIT
BARRIER_OUTPUT = (moderngl.TEXTURE_FETCH_BARRIER_BIT | moderngl.TEXTURE_UPDATE_BARRIER_BIT
                  | moderngl.FRAMEBUFFER_BARRIER_BIT | moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT)


@functools.lru_cache(maxsize=16)
def layer_cells(kernel: Kernel) -> np.ndarray:
    """u_layer_cell: each interleaved layer's offset-table row (fixed per kernel; built once,
    not every frame)."""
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


def check_size(size) -> None:
    w, h = size
    if w > MAX_SIZE[0] or h > MAX_SIZE[1]:
        raise GpuError(f"setting 'render.size' = {w}x{h} is too large for SSAO: expected at most "
                       f"{MAX_SIZE[0]}x{MAX_SIZE[1]}")


class SsaoPass(Pass):
    name = "ssao"
    reads = ("gbuffer.linear_depth", "gbuffer.normal")
    writes = ("ao", "ssao.depth_layers", "ssao.ao_layers")
    times_own_steps = True

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.full = Resources()     # key: size -> AO output and its framebuffer
        self.blur_res = Resources()  # key: size -> blur intermediate and output
        self.layers = Resources()   # key: (size, N) -> layer arrays and per-layer framebuffers
        self.layer_buffers = Resources()  # key: (size, N) -> depth-layer storage buffer (layer_fetch=buffer)
        self.table = Resources()    # key: Kernel -> offset-table storage buffer
        self._vaos: dict = {}

    def needed(self, frame: Frame) -> bool:
        return bool(frame.settings["ssao.enabled"])

    def execute(self, frame: Frame):
        params = SsaoParams.from_settings(frame.settings)
        frame["ao"] = self.run(frame, params)
        if params.interleave > 1:
            if not params.layer_buffer:
                frame["ssao.depth_layers"] = self.depth_layers
            if not params.fused:  # fused: no AO layers exist
                frame["ssao.ao_layers"] = self.ao_layers
        frame.stats["ssao.jitter_tile"] = params.kernel().tile

    # -- one run ----------------------------------------------------------------------------
    def run(self, frame: Frame, params: SsaoParams, timed: bool = True) -> moderngl.Texture:
        """Compute AO for ``params`` from the frame's G-buffer; returns the AO texture (owned by
        this pass, valid until the next run or a size change)."""
        check_size(frame.size)
        step = frame.step if timed else (lambda name: nullcontext())
        kernel = params.kernel()
        self._ensure_full(frame.size)
        self._ensure_table(kernel)
        compute = params.path == "compute"
        NEUTRAL.apply(self.ctx)  # also run outside the renderer (references, debug views)
        n = kernel.interleave
        if n == 1:
            with step("ssao.ao"):
                self._baseline(frame, params, kernel, compute)
        else:
            self._ensure_layers(frame.size, n)
            if params.layer_buffer:
                self._ensure_layer_buffer(frame.size, n)
            with step("ssao.deinterleave"):
                self._deinterleave(frame, n, compute, params.layer_buffer)
            with step("ssao.ao"):
                self._layer_ao(frame, params, kernel, compute)
            if not params.fused:
                with step("ssao.interleave"):
                    self._interleave(frame, n, compute)
        if not params.blur:
            return self.ao
        self._ensure_blur(frame.size)
        with step("ssao.blur"):
            self._blur(frame, compute)
        return self.ao_blurred

    # -- resources --------------------------------------------------------------------------
    def _ensure_full(self, size):
        if not self.full.stale(size):
            return
        self.full.reset(size)
        self.ao = self.full.keep(self._texture(size))
        self.ao_fbo = self.full.keep(self.ctx.framebuffer([self.ao]))

    def _ensure_blur(self, size):
        if not self.blur_res.stale(size):
            return
        self.blur_res.reset(size)
        self.ao_half_blurred = self.blur_res.keep(self._texture(size))
        self.ao_blurred = self.blur_res.keep(self._texture(size))
        self.half_fbo = self.blur_res.keep(self.ctx.framebuffer([self.ao_half_blurred]))
        self.blurred_fbo = self.blur_res.keep(self.ctx.framebuffer([self.ao_blurred]))

    def _ensure_layers(self, size, n):
        key = (tuple(size), n)
        if not self.layers.stale(key):
            return
        self.layers.reset(key)
        ctx, ls, count = self.ctx, layer_size(size, n), n * n
        self.depth_layers = self.layers.keep(ctx.texture_array((*ls, count), 1, dtype="f4"))
        self.ao_layers = self.layers.keep(ctx.texture_array((*ls, count), 1, dtype="f2"))
        for t in (self.depth_layers, self.ao_layers):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        mrt = min(count, MAX_MRT)
        self.deinterleave_fbos = []
        for first in range(0, count, mrt):
            fbo = self.layers.keep(ctx.framebuffer([self.depth_layers] * mrt))
            attach_layers(ctx, fbo, self.depth_layers, first)
            self.deinterleave_fbos.append((first, fbo))
        self.ao_layer_fbos = []
        for k in range(count):
            fbo = self.layers.keep(ctx.framebuffer([self.ao_layers]))
            attach_layers(ctx, fbo, self.ao_layers, k)
            self.ao_layer_fbos.append(fbo)

    def _ensure_layer_buffer(self, size, n):
        key = (tuple(size), n)
        if not self.layer_buffers.stale(key):
            return
        self.layer_buffers.reset(key)
        self.layer_pitch, self.layer_rows = layer_buffer_layout(size, n)
        floats = n * n * self.layer_rows * self.layer_pitch
        self.depth_layer_buffer = self.layer_buffers.keep(self.ctx.buffer(reserve=4 * floats))

    def _layer_buffer_uniforms(self, p):
        self.depth_layer_buffer.bind_to_storage_buffer(B_DEPTH_LAYERS)
        write_uniform(p, "u_layer_pitch", self.layer_pitch)
        write_uniform(p, "u_layer_rows", self.layer_rows)

    def _ensure_table(self, kernel: Kernel):
        if not self.table.stale(kernel):
            return
        self.table.reset(kernel)
        self.kernel_buffer = self.table.keep(self.ctx.buffer(kernel_entries(kernel).tobytes()))
        self.kernel_cells = len(kernel.cells)

    def _texture(self, size):
        t = self.ctx.texture(size, 1, dtype="f2")
        t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        t.repeat_x = t.repeat_y = False
        return t

    # -- programs ---------------------------------------------------------------------------
    def _program(self, path: str, compute: bool, **defines):
        """One shader file, two entry points: SSAO_COMPUTE picks the compute or fragment main."""
        defines["SSAO_COMPUTE"] = int(compute)
        if compute:
            return self.shaders.compute(path, defines)
        return self.shaders.program("common/fullscreen.vert", path, defines=defines)

    def _draw(self, handle):
        vao_gen = self._vaos.get(id(handle))
        if vao_gen is None or vao_gen[1] != handle.generation:
            if vao_gen is not None:
                vao_gen[0].release()
            vao_gen = self._vaos[id(handle)] = (fullscreen_triangle(self.ctx, handle.program), handle.generation)
        vao_gen[0].render(vertices=3)

    def _kernel_uniforms(self, p, frame: Frame, params: SsaoParams, kernel: Kernel):
        proj = frame.camera.proj
        frame["gbuffer.normal"].use(U_NORMAL)
        self.kernel_buffer.bind_to_storage_buffer(B_KERNEL)
        for name, value in (("u_normal", U_NORMAL), ("u_depth", U_DEPTH), ("u_kernel_cells", self.kernel_cells),
                            ("u_depth_layers", U_DEPTH_LAYERS), ("u_size", tuple(frame.size)),
                            ("u_grid", kernel.interleave), ("u_samples", kernel.samples),
                            ("u_radius_px", kernel.radius_px), ("u_far", float(frame.camera.far)),
                            ("u_inv_proj", (1.0 / float(proj[0, 0]), 1.0 / float(proj[1, 1]))),
                            ("u_intensity", params.intensity), ("u_tile", kernel.tile)):
            write_uniform(p, name, value)
        write_uniform(p, "u_view", frame.camera.view)

    # -- steps ------------------------------------------------------------------------------
    def _baseline(self, frame, params, kernel, compute):
        handle = self._program("ssao/ao_main.glsl", compute, SSAO_INTERLEAVED=0, SSAO_LAYER_BUFFER=0)
        p = handle.program
        frame["gbuffer.linear_depth"].use(U_DEPTH)
        self._kernel_uniforms(p, frame, params, kernel)
        if compute:
            write_uniform(p, "u_grid_size", tuple(frame.size))
            self.ao.bind_to_image(0, read=False, write=True)
            self._dispatch(p, frame.size)
            self._barrier(BARRIER_OUTPUT)
        else:
            self.ao_fbo.use()
            self._draw(handle)

    def _deinterleave(self, frame, n, compute, layer_buffer):
        count = n * n
        mrt = min(count, MAX_MRT)
        defines = dict(SSAO_GRID=n, SSAO_LAYER_BUFFER=int(layer_buffer))
        if not compute:
            defines["SSAO_MRT"] = mrt
        handle = self._program("ssao/deinterleave.glsl", compute, **defines)
        p = handle.program
        frame["gbuffer.linear_depth"].use(U_DEPTH)
        for name, value in (("u_depth", U_DEPTH), ("u_size", tuple(frame.size))):
            write_uniform(p, name, value)
        if compute:
            if layer_buffer:
                self._layer_buffer_uniforms(p)
            else:
                self.depth_layers.bind_to_image(0, read=False, write=True)
            self._dispatch(p, layer_size(frame.size, n))  # one work group per GROUP x GROUP layer texels
            self._barrier(BARRIER_LAYER_BUFFER if layer_buffer else BARRIER_NEXT_STEP)
            return
        for first, fbo in self.deinterleave_fbos:
            fbo.use()
            write_uniform(p, "u_first_layer", first)
            self._draw(handle)

    def _layer_ao(self, frame, params, kernel, compute):
        n = kernel.interleave
        handle = self._program("ssao/ao_main.glsl", compute, SSAO_INTERLEAVED=1,
                               SSAO_LAYER_BUFFER=int(params.layer_buffer), SSAO_FUSED_INTERLEAVE=int(params.fused))
        p = handle.program
        self._kernel_uniforms(p, frame, params, kernel)
        if params.layer_buffer:
            self._layer_buffer_uniforms(p)
        else:
            self.depth_layers.use(U_DEPTH_LAYERS)
        write_uniform(p, "u_layer_cell", layer_cells(kernel))
        if compute:
            ls = layer_size(frame.size, n)
            write_uniform(p, "u_grid_size", ls)
            if params.fused:
                self.ao.bind_to_image(0, read=False, write=True)
                self._dispatch(p, ls, layers=n * n)
                self._barrier(BARRIER_OUTPUT)
                return
            self.ao_layers.bind_to_image(0, read=False, write=True)
            self._dispatch(p, ls, layers=n * n)
            self._barrier(BARRIER_NEXT_STEP)
            return
        for k in range(n * n):
            write_uniform(p, "u_layer", k)
            self.ao_layer_fbos[k].use()
            self._draw(handle)

    def _interleave(self, frame, n, compute):
        handle = self._program("ssao/interleave.glsl", compute, SSAO_GRID=n)
        p = handle.program
        self.ao_layers.use(U_AO_LAYERS)
        for name, value in (("u_ao_layers", U_AO_LAYERS), ("u_size", tuple(frame.size))):
            write_uniform(p, name, value)
        if compute:
            self.ao.bind_to_image(0, read=False, write=True)
            self._dispatch(p, layer_size(frame.size, n))  # one work group per GROUP x GROUP layer texels
            self._barrier(BARRIER_OUTPUT)
        else:
            self.ao_fbo.use()
            self._draw(handle)

    def _blur(self, frame, compute):
        handle = self._program("ssao/blur.glsl", compute)
        p = handle.program
        frame["gbuffer.linear_depth"].use(U_DEPTH)
        for name, value in (("u_ao_in", U_AO_IN), ("u_depth", U_DEPTH), ("u_size", tuple(frame.size)),
                            ("u_far", float(frame.camera.far))):
            write_uniform(p, name, value)
        for src, dst, fbo, direction, barrier in (
                (self.ao, self.ao_half_blurred, self.half_fbo, (1, 0), BARRIER_NEXT_STEP),
                (self.ao_half_blurred, self.ao_blurred, self.blurred_fbo, (0, 1), BARRIER_OUTPUT)):
            src.use(U_AO_IN)
            write_uniform(p, "u_dir", direction)
            if compute:
                dst.bind_to_image(0, read=False, write=True)
                self._dispatch(p, frame.size)
                self._barrier(barrier)
            else:
                fbo.use()
                self._draw(handle)

    def _dispatch(self, program, grid, layers: int = 1):
        w, h = grid
        program.run(-(-w // GROUP), -(-h // GROUP), layers)

    def _barrier(self, bits):
        self.ctx.memory_barrier(bits)

    def release(self):
        for vao, _ in self._vaos.values():
            vao.release()
        self._vaos.clear()
        for r in (self.full, self.blur_res, self.layers, self.layer_buffers, self.table):
            r.release()
