"""SSAO on a large, sparse, jittered kernel, as the talk's Part 2: full-res jittered baseline
(ssao.interleave=1) or NxN interleaved rendering (2, 4), by fragment shaders (the talk) or
compute shaders (ssao.path=compute), with an optional depth-aware blur.

Interleaved steps, each GPU-timed:
  ssao.deinterleave  depth -> N*N-layer R32F array of iDivUp(W,N) x iDivUp(H,N), and (with
                     ssao.normal_fetch=layers, the default) the normals -> an RGBA16F array of
                     the same layers (raster: 4x4 = 2 draws of 8 MRTs, 2x2 = 1 draw of 4, as
                     many again for the normals; compute: one dispatch for both, a shared-memory
                     transpose per tile; compute with ssao.layer_fetch=buffer: the depth texels
                     into a storage buffer instead)
  ssao.ao            raster: one jitter-free draw per layer, the layer's jitter a constant (the
                     draws into one layered framebuffer, the layer the draw's number, v_draw);
                     compute: one dispatch over all layers (layer = work group z, the group's
                     shape ssao.group_shape), the depth by texelFetch of the array or (buffer)
                     by storage-buffer loads, the normal from the layer's own normal layer
                     (ssao.normal_fetch=full: from the full-res buffer, a stride-N fetch)
  ssao.interleave    raster: one draw, one texture-array fetch per pixel; compute: one
                     dispatch, the transpose back
  ssao.blur          two separable depth-aware passes (ssao.blur)
The baseline is the single step ssao.ao (plus the blur). All paths share shaders/ssao/ao.glsl;
SSAO_COMPUTE and SSAO_INTERLEAVED select entry points of the same files. The sample offsets
come from app/ssao/kernel.py as a small storage buffer, so every path (and the Python
mirror) uses the same addresses. What is fixed for a run (size, camera, kernel, layer cells)
is the std140 block SsaoRun of app/ssao/interface.py, written when it changes and bound once
per run with the storage buffers; units and bindings are that module's CONSTANTS.

Writes frame["ao"] (R16F, render.size, 1 = unoccluded) and, when interleaved, the debug arrays
frame["ssao.depth_layers"] (not with compute + ssao.layer_fetch=buffer: the layers are then in
the storage buffer only, as a second copy would add a full write of them to the timed step)
and frame["ssao.ao_layers"].
"""
from __future__ import annotations

from contextlib import nullcontext

import moderngl

from app.frame import Frame, Pass, Resources
from app.gpu.glext import attach_layers
from app.gpu.interface import BlockBuffer
from app.gpu.limits import cover
from app.gpu.state import NEUTRAL, Drawables
from app.ssao.interface import (B_DEPTH_LAYERS, B_KERNEL, GROUP, I_NORMALS, I_OUT, RUN_BLOCK, U_AO_IN, U_AO_LAYERS,
                                U_DEPTH, U_DEPTH_LAYERS, U_NORMAL, U_NORMAL_LAYERS, kernel_entries, layer_buffer_layout,
                                run_values)
from app.ssao.kernel import Kernel, layer_size
from app.ssao.params import SsaoParams, check_size

MAX_MRT = 8

# glMemoryBarrier bits after a compute step's imageStores. The next SSAO step reads them by
# texelFetch only; the pass's outputs (ao and the debug layer arrays) go on to texture fetches
# (composite, debug views), read-backs (captures, tests), framebuffer blits and image loads.
BARRIER_NEXT_STEP = moderngl.TEXTURE_FETCH_BARRIER_BIT
# After the deinterleave into the layer buffer: the AO step reads it by storage-buffer loads.
BARRIER_LAYER_BUFFER = moderngl.SHADER_STORAGE_BARRIER_BIT
BARRIER_OUTPUT = (moderngl.TEXTURE_FETCH_BARRIER_BIT | moderngl.TEXTURE_UPDATE_BARRIER_BIT
                  | moderngl.FRAMEBUFFER_BARRIER_BIT | moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT)


class SsaoPass(Pass):
    name = "ssao"
    reads = ("gbuffer.linear_depth", "gbuffer.normal")
    writes = ("ao", "ssao.depth_layers", "ssao.ao_layers")
    state = NEUTRAL  # every step: no depth, no blending (compute steps ignore it)
    times_own_steps = True

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.full = Resources()     # key: size -> AO output and its framebuffer
        self.blur_res = Resources()  # key: size -> blur intermediate and output
        self.layers = Resources()   # key: (size, N) -> layer arrays and per-layer framebuffers
        self.layer_buffers = Resources()  # key: (size, N) -> depth-layer storage buffer (layer_fetch=buffer)
        self.normal_res = Resources()  # key: (size, N) -> normal-layer array and its framebuffers (normal_fetch=layers)
        self.table = Resources()    # key: Kernel -> offset-table storage buffer
        self.run_block = BlockBuffer(ctx, RUN_BLOCK)
        self.drawables = Drawables(ctx)
        # The raster AO step's layer draws into one layered framebuffer, bound once, where the
        # vertex shader can pick the layer; else one framebuffer per layer (the same draws).
        self.layered = "GL_ARB_shader_viewport_layer_array" in ctx.extensions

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
        n = kernel.interleave
        self._prepare(frame, params, kernel)
        self.state.apply(self.ctx)  # also run outside the renderer (references, debug views)
        if n == 1:
            with step("ssao.ao"):
                self._baseline(frame, params)
        else:
            with step("ssao.deinterleave"):
                self._deinterleave(frame, params)
            with step("ssao.ao"):
                self._layer_ao(frame, params, n)
            if not params.fused:
                with step("ssao.interleave"):
                    self._interleave(frame, params, n)
        if not params.blur:
            return self.ao
        self._ensure_blur(frame.size)
        with step("ssao.blur"):
            self._blur(frame, params)
        return self.ao_blurred

    def _prepare(self, frame: Frame, params: SsaoParams, kernel: Kernel):
        """The run's targets and tables, its SsaoRun block and its storage buffers, bound once."""
        n = kernel.interleave
        self._ensure_full(frame.size)
        self._ensure_table(kernel)
        if n > 1:
            self._ensure_layers(frame.size, n)
        if params.layer_normals:
            self._ensure_normal_layers(frame.size, n, params.packed_normals)
        if params.layer_buffer:
            self._ensure_layer_buffer(frame.size, n)
            self.depth_layer_buffer.bind_to_storage_buffer(B_DEPTH_LAYERS)
        self.kernel_buffer.bind_to_storage_buffer(B_KERNEL)
        self.run_block.write(run_values(frame.camera, frame.size, kernel, params.intensity, params.layer_buffer))
        self.run_block.bind()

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
        self.deinterleave_fbos = self._mrt_fbos(self.layers, self.depth_layers)
        self.ao_layer_fbos = []  # per layer k, its target: all the layered one, or each its own
        for k in range(count):
            fbo = self.ao_layer_fbos[0] if self.layered and k else self.layers.keep(ctx.framebuffer([self.ao_layers]))
            if not self.layered:
                attach_layers(ctx, fbo, self.ao_layers, k)
            self.ao_layer_fbos.append(fbo)

    def _ensure_normal_layers(self, size, n, packed: bool):
        key = (tuple(size), n, packed)
        if not self.normal_res.stale(key):
            return
        self.normal_res.reset(key)
        # RGBA16F as the G-buffer's normal (the layers hold its values unchanged), or one R32UI
        # octahedral word (shaders/ssao/normal_pack.glsl).
        components, dtype = (1, "u4") if packed else (4, "f2")
        self.normal_layers = self.normal_res.keep(self.ctx.texture_array((*layer_size(size, n), n * n), components,
                                                                         dtype=dtype))
        self.normal_layers.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.normal_fbos = self._mrt_fbos(self.normal_res, self.normal_layers)

    def _mrt_fbos(self, res: Resources, array) -> list:
        """(first layer, framebuffer) per raster deinterleave draw into ``array``: MAX_MRT
        layers per draw (the talk: 4x4 = 2 draws of 8 MRTs, 2x2 = 1 draw of 4)."""
        count = array.layers
        mrt = min(count, MAX_MRT)
        out = []
        for first in range(0, count, mrt):
            fbo = res.keep(self.ctx.framebuffer([array] * mrt))
            attach_layers(self.ctx, fbo, array, first)
            out.append((first, fbo))
        return out

    def _ensure_layer_buffer(self, size, n):
        key = (tuple(size), n)
        if not self.layer_buffers.stale(key):
            return
        self.layer_buffers.reset(key)
        pitch, rows = layer_buffer_layout(size, n)
        self.depth_layer_buffer = self.layer_buffers.keep(self.ctx.buffer(reserve=4 * n * n * rows * pitch))

    def _ensure_table(self, kernel: Kernel):
        if not self.table.stale(kernel):
            return
        self.table.reset(kernel)
        self.kernel_buffer = self.table.keep(self.ctx.buffer(kernel_entries(kernel).tobytes()))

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

    def _fill(self, handle, compute: bool, target, fbo, grid, barrier, layers: int = 1, group=(GROUP, GROUP),
              draw: int = 0):
        """Run ``handle`` over ``grid``: a dispatch of ``group``-shaped work groups storing to
        image ``target`` then ``barrier`` (compute), or a fullscreen draw into ``fbo`` (fragment)
        whose shaders see ``draw`` as v_draw (common/fullscreen.vert)."""
        if not compute:
            fbo.use()
            self.drawables.render(handle, vertices=3, first=3 * draw)
            return
        if target is not None:
            target.bind_to_image(I_OUT, read=False, write=True)
        handle.program.run(*cover(grid, group), layers)
        self.ctx.memory_barrier(barrier)

    # -- steps ------------------------------------------------------------------------------
    @staticmethod
    def ao_defines(params: SsaoParams) -> dict:
        """The defines of the AO step's program (ssao/ao_main.glsl) for ``params``."""
        interleaved = params.interleave > 1
        defines = dict(SSAO_INTERLEAVED=int(interleaved), SSAO_LAYER_BUFFER=int(params.layer_buffer))
        if interleaved:
            defines.update(SSAO_FUSED_INTERLEAVE=int(params.fused), SSAO_LAYER_NORMALS=int(params.layer_normals),
                           SSAO_NORMALS_PACKED=int(params.packed_normals))
        if params.compute:
            defines["SSAO_AO_GROUP_X"], defines["SSAO_AO_GROUP_Y"] = params.ao_group
        return defines

    def _baseline(self, frame, params):
        handle = self._program("ssao/ao_main.glsl", params.compute, **self.ao_defines(params))
        frame["gbuffer.linear_depth"].use(U_DEPTH)
        frame["gbuffer.normal"].use(U_NORMAL)
        self._fill(handle, params.compute, self.ao, self.ao_fbo, frame.size, BARRIER_OUTPUT, group=params.ao_group)

    def _deinterleave(self, frame, params):
        n, compute, normals = params.interleave, params.compute, params.layer_normals
        defines = dict(SSAO_GRID=n, SSAO_LAYER_BUFFER=int(params.layer_buffer))
        frame["gbuffer.linear_depth"].use(U_DEPTH)
        frame["gbuffer.normal"].use(U_NORMAL)
        if compute:  # one dispatch for depth and normals, one work group per GROUP x GROUP layer texels
            handle = self._program("ssao/deinterleave.glsl", True, SSAO_LAYER_NORMALS=int(normals),
                                   SSAO_NORMALS_PACKED=int(params.packed_normals), **defines)
            target, barrier = (None, BARRIER_LAYER_BUFFER) if params.layer_buffer else (self.depth_layers, BARRIER_NEXT_STEP)
            if normals:
                self.normal_layers.bind_to_image(I_NORMALS, read=False, write=True)
                barrier |= BARRIER_NEXT_STEP  # the AO step fetches the normal layers
            self._fill(handle, True, target, None, layer_size(frame.size, n), barrier)
            return
        defines["SSAO_MRT"] = min(n * n, MAX_MRT)
        draws = [(0, self.deinterleave_fbos)] + ([(1, self.normal_fbos)] if normals else [])
        for what, fbos in draws:  # the depth layers, then the normal layers: draws of the same shape
            handle = self._program("ssao/deinterleave.glsl", False, SSAO_LAYER_NORMALS=what,
                                   SSAO_NORMALS_PACKED=int(params.packed_normals), **defines)
            for first, fbo in fbos:
                self._fill(handle, False, None, fbo, frame.size, None, draw=first // defines["SSAO_MRT"])

    def _layer_ao(self, frame, params, n):
        layered = {"FULLSCREEN_LAYER": 1} if self.layered and not params.compute else {}
        handle = self._program("ssao/ao_main.glsl", params.compute, **self.ao_defines(params), **layered)
        if params.layer_normals:
            self.normal_layers.use(U_NORMAL_LAYERS)
        else:
            frame["gbuffer.normal"].use(U_NORMAL)
        if not params.layer_buffer:
            self.depth_layers.use(U_DEPTH_LAYERS)
        if params.compute:  # all layers in one dispatch, layer = work group z
            target, barrier = (self.ao, BARRIER_OUTPUT) if params.fused else (self.ao_layers, BARRIER_NEXT_STEP)
            self._fill(handle, True, target, None, layer_size(frame.size, n), barrier, layers=n * n,
                       group=params.ao_group)
            return
        for k in range(n * n):
            if k == 0 or not self.layered:
                self.ao_layer_fbos[k].use()
            self.drawables.render(handle, vertices=3, first=3 * k)

    def _interleave(self, frame, params, n):
        handle = self._program("ssao/interleave.glsl", params.compute, SSAO_GRID=n)
        self.ao_layers.use(U_AO_LAYERS)
        # compute: one work group per GROUP x GROUP layer texels
        self._fill(handle, params.compute, self.ao, self.ao_fbo, layer_size(frame.size, n), BARRIER_OUTPUT)

    def _blur(self, frame, params):
        frame["gbuffer.linear_depth"].use(U_DEPTH)
        for src, dst, fbo, (dx, dy), barrier in (
                (self.ao, self.ao_half_blurred, self.half_fbo, (1, 0), BARRIER_NEXT_STEP),
                (self.ao_half_blurred, self.ao_blurred, self.blurred_fbo, (0, 1), BARRIER_OUTPUT)):
            # One program per direction (a define), so a frame like the last writes no uniform.
            handle = self._program("ssao/blur.glsl", params.compute, SSAO_BLUR_DIR_X=dx, SSAO_BLUR_DIR_Y=dy)
            src.use(U_AO_IN)
            self._fill(handle, params.compute, dst, fbo, frame.size, barrier)

    def release(self):
        self.drawables.release()
        self.run_block.release()
        for r in (self.full, self.blur_res, self.layers, self.layer_buffers, self.normal_res, self.table):
            r.release()
