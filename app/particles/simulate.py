"""The particles on the GPU (issue 12, item 1): shaders/particles/simulate.comp evaluates the
closed form of app/particles/closed_form.py for every particle into ``particles.buffer``, the
records every later pass reads (vec4(position, radius), vec4(color, alpha) per particle).

The emitter table (one row of len(SLOTS) uvec4, GLSL SIM_EMITTER_SLOTS, per emitter: its first particle, count, seed,
shape and kind, then its float parameters as bits) is uploaded when the particle system
changes, which the renderer makes only when the emitters change; per frame the CPU writes the
time (the SimParams block, uniform-block binding 10) and dispatches: no per-particle data.
The renderer runs it before the passes, timed as the GPU scope ``simulate``.

A particle count is refused before any buffer is made (``check_particle_memory``): the bounds,
the sort's keys and the PSM's voxelizations bind the records whole, so they must fit one
storage block (GL_MAX_SHADER_STORAGE_BLOCK_SIZE: llvmpipe's 128 MiB holds 4M particles, so the
schema's 16M are refused there), and where the driver tells the free video memory
(GL_NVX_gpu_memory_info) the records and the sort's buffers must fit it.
"""
from __future__ import annotations

import numpy as np

from app.errors import GpuError, PsmlabError
from app.gpu.glext import get_integer
from app.gpu.interface import BlockBuffer, GlslConstants, UniformBlock
from app.gpu.limits import grid
from app.particles.bindings import MIB, check_storage_block, max_storage_block_bytes, reserve_buffers
from app.particles.closed_form import KINDS, SHAPES
from app.particles.sort import sort_bytes

SIM_GROUP = 256  # threads per work group, one particle each
RECORD_BYTES = 32  # vec4(position, radius), vec4(color, alpha)
# The slots (uvec4) of an emitter's row of the table.
SLOTS = ("head", "center_radius", "extent_motion", "color_alpha", "plume_rise", "plume_path")

CONSTANTS = GlslConstants("particles/simulate.glsl", {
    "SIM_GROUP": SIM_GROUP,
    "SIM_EMITTERS_BUFFER": 0,   # storage buffer: the emitter table
    "SIM_PARTICLES_BUFFER": 1,  # storage buffer: particles.buffer
    "SIM_EMITTER_SLOTS": len(SLOTS),
    **{f"SIM_SLOT_{name.upper()}": i for i, name in enumerate(SLOTS)},
}, doc="app/particles/simulate.py")

PARAMS = UniformBlock("particles/sim_params.glsl", "SimParams", binding=10, fields=(
    ("u_time", "float"),   # seconds (render.time)
    ("u_count", "uint"),   # particles of this dispatch
    ("u_emitters", "uint"),  # rows of the emitter table
    ("u_groups_x", "uint"),  # work groups per row of the dispatch
    ("u_first", "uint"),   # the first particle of this dispatch (a chunk of the buffer)
))


def emitter_table(emitters) -> np.ndarray:
    """(max(len(emitters), 1), len(SLOTS), 4) uint32: each emitter's row of the table, in order (one
    row of zeros for no emitter: a GL buffer is never empty)."""
    rows = np.zeros((max(len(emitters), 1), len(SLOTS), 4), np.uint32)
    first = 0
    for i, e in enumerate(emitters):
        floats = np.zeros((len(SLOTS), 4), np.float32)
        floats[1] = (*e.center, e.radius)
        floats[2] = (*e.extent, e.motion)
        floats[3] = (*e.color, e.alpha)
        floats[4] = (e.rise_speed, e.spread, e.lifetime, np.float32(1.0 / e.lifetime))  # 1/L as numpy's
        floats[5] = (e.path_radius, e.path_speed, 0.0, 0.0)
        rows[i] = floats.view(np.uint32)
        rows[i, 0] = (first, e.count, e.seed, SHAPES.index(e.shape) | KINDS.index(e.kind) << 8)
        first += e.count
    return rows


# GL_NVX_gpu_memory_info (NVIDIA): the free video memory in KiB. GL has no portable query.
GL_GPU_MEMORY_INFO_CURRENT_AVAILABLE_VIDMEM_NVX = 0x9049


def free_video_memory_bytes(ctx) -> int | None:
    """Free GPU memory where the driver tells it (NVIDIA), else None."""
    if "GL_NVX_gpu_memory_info" not in ctx.extensions:
        return None
    return get_integer(ctx, GL_GPU_MEMORY_INFO_CURRENT_AVAILABLE_VIDMEM_NVX) * 1024


def particle_memory_bytes(count: int) -> int:
    """The GPU memory ``count`` particles take in every frame: their records and the
    back-to-front sort's buffers (app/particles/sort.py, at its smallest capacity of 1024)."""
    return max(count, 1) * RECORD_BYTES + sort_bytes(max(count, 1024))


def check_particle_memory(ctx, count: int) -> None:
    """Refuse ``count`` particles, before anything is allocated, where their records cannot be
    bound whole or (where the driver tells it) their buffers do not fit the free GPU memory."""
    check_storage_block(ctx, count * RECORD_BYTES, count,
                        "the particle records (bound whole by the bounds, the sort's keys and the PSM)")
    free, need = free_video_memory_bytes(ctx), particle_memory_bytes(count)
    if free is not None and need > free:
        raise GpuError(f"particles.count={count}: the particle records and the back-to-front sort need "
                       f"{need / MIB:.0f} MiB ({need} bytes) of GPU memory; this GPU has {free / MIB:.0f} MiB free "
                       f"(GL_NVX_gpu_memory_info); lower particles.count")


def chunks(count: int, max_block_bytes: int) -> list[tuple[int, int]]:
    """(first, count) pieces of the record buffer that each fit one storage block binding
    (GL_MAX_SHADER_STORAGE_BLOCK_SIZE: 128 MiB, 4M particles, on llvmpipe), each a whole number
    of work groups so every binding offset stays aligned."""
    step = max(SIM_GROUP, max_block_bytes // RECORD_BYTES // SIM_GROUP * SIM_GROUP)
    return [(first, min(step, count - first)) for first in range(0, count, step)]


def dispatch_groups(count: int) -> tuple[int, int]:
    """(x, y) work groups covering ``count`` particles, x within GL's guaranteed limit."""
    return grid(-(-count // SIM_GROUP))


class ParticleSimulation:
    """The renderer's first step of a frame: particles.buffer from the closed form at its time.
    A renderer step, not a pass, so every pipeline (a single pass in a test or a sampler
    included) gets the particle buffer the renderer always gave it."""

    def __init__(self, ctx, shaders):
        self.ctx, self.shaders = ctx, shaders
        self.params = BlockBuffer(ctx, PARAMS)
        self.table = None
        self.records = None
        self.system = None  # the app.scene.ParticleSystem the table was written from
        self.max_block_bytes = max_storage_block_bytes(ctx)  # one binding's limit

    def _upload(self, system) -> None:
        """The emitter table and the record buffer, when the system changed (identity)."""
        if system is self.system:
            return
        check_particle_memory(self.ctx, system.count)
        table = emitter_table(system.emitters).tobytes()
        if self.table is None or self.table.size != len(table):
            self._release(self.table)
            self.table = self.ctx.buffer(reserve=len(table))
        self.table.write(table)
        nbytes = max(system.count, 1) * RECORD_BYTES
        if self.records is None or self.records.size != nbytes:
            self._release(self.records)
            self.records = self.system = None
            buffers, refused = reserve_buffers(self.ctx, (nbytes,))
            if refused:
                raise PsmlabError(f"particles.count={system.count}: the particle buffer of {nbytes / MIB:.0f} MiB "
                                  f"({nbytes} bytes) was refused by this GPU ({refused}); lower particles.count")
            (self.records,) = buffers
        self.system = system

    def run(self, system, time: float):
        """particles.buffer (system.count records, at least one record's bytes) at ``time``."""
        self._upload(system)
        if system.count:
            ctx = self.ctx
            program = self.shaders.compute("particles/simulate.comp").program
            self.table.bind_to_storage_buffer(CONSTANTS["SIM_EMITTERS_BUFFER"])
            pieces = chunks(system.count, self.max_block_bytes)
            for first, count in pieces:
                gx, gy = dispatch_groups(count)
                self.params.write({"u_time": time, "u_count": count, "u_emitters": len(system.emitters),
                                   "u_groups_x": gx, "u_first": first})
                self.params.bind()
                self.records.bind_to_storage_buffer(CONSTANTS["SIM_PARTICLES_BUFFER"], offset=first * RECORD_BYTES,
                                                    size=count * RECORD_BYTES)
                program.run(gx, gy, 1)
            # The draw reads the records as vertices, compute passes as storage, export reads them back.
            ctx.memory_barrier(ctx.VERTEX_ATTRIB_ARRAY_BARRIER_BIT | ctx.SHADER_STORAGE_BARRIER_BIT
                               | ctx.BUFFER_UPDATE_BARRIER_BIT)
            if len(pieces) > 1:  # one piece is the whole buffer already
                self.records.bind_to_storage_buffer(CONSTANTS["SIM_PARTICLES_BUFFER"])  # whole again for readers
        return self.records

    @staticmethod
    def _release(buffer) -> None:
        if buffer is not None:
            buffer.release()

    def release(self) -> None:
        self._release(self.table)
        self._release(self.records)
        self.params.release()
        self.table = self.records = self.system = None


def read_records(buffer, count: int) -> np.ndarray:
    """(count, 8) float32 of a particle buffer, read back: what the GPU computed."""
    if count == 0:
        return np.zeros((0, 8), np.float32)
    return np.frombuffer(buffer.read(size=count * RECORD_BYTES), np.float32).reshape(count, 8).copy()
