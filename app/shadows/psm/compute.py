"""psm.voxelize=compute, STEP 2 (shaders/shadows/psm/voxelize.comp): one workgroup per particle
adds its local optical depth to the r32ui accumulator and marks its coverage tiles and
occupancy bits; no clear step (propagation leaves the accumulator and the next frame's mask at 0).
count_splats runs the same shader counting instead of writing: the bench's atomics count."""
from __future__ import annotations

import math

import numpy as np

from app.gpu.limits import grid
from app.gpu.uniforms import write_uniform
from app.shadows.psm.constants import ACCUM_SAT, ACCUM_SCALE, ACCUM_TAU_MAX_LOCAL, CONSTANTS, SPLAT_COUNTS


def may_saturate(particles) -> bool:
    """Whether any accumulator voxel could reach saturation this frame: each particle adds
    to a voxel at most once, and at most the units of the most opaque particle (alpha times
    a falloff <= 1). When not, voxelize.comp uses atomics whose result it never waits for."""
    count = int(particles.count)
    if count == 0:
        return False
    alpha = particles.max_alpha()
    tau = -math.log1p(-alpha) if alpha < 1.0 else math.inf
    units = min(tau, ACCUM_TAU_MAX_LOCAL) * ACCUM_SCALE + 2.0  # + float32 rounding on the GPU
    return count * units >= ACCUM_SAT


def voxelize(technique, frame, defines: dict) -> None:
    """Bind what the voxelization writes (it stays bound for the propagation) and run it."""
    t = technique
    program = t.shaders.compute("shadows/psm/voxelize.comp", defines=defines).program
    frame["particles.buffer"].bind_to_storage_buffer(CONSTANTS["PSM_PARTICLES_BUFFER"])
    t.accum.bind_to_image(CONSTANTS["PSM_IMAGE_ACCUM"], read=True, write=True)
    if t.layout.coverage:
        t.masks[0].bind_to_image(CONSTANTS["PSM_IMAGE_MASK"], read=True, write=True)
        t.occupancy[0].bind_to_image(CONSTANTS["PSM_IMAGE_OCCUPANCY"], read=True, write=True)
    write_uniform(program, "u_may_saturate", may_saturate(frame.particles))
    count = int(frame.particles.count)
    write_uniform(program, "u_count", count)
    program.run(*grid(count), 1)  # one work group per particle


def count_splats(technique, particles_buffer, count: int) -> dict:
    """{name: n} of SPLAT_COUNTS for ``count`` particles of ``particles_buffer`` in the grid and
    volume of the technique's last frame: voxelize.comp with PSM_COUNT_SPLATS, which walks the
    loops of the real voxelization and counts the global atomics it would issue, writing
    nothing else. The compute and binned voxelizations touch the same texels
    (shadows/psm/footprint.glsl), so ``accumulator_adds`` is also the binned path's shared adds,
    and the raster path's blended texels for particles at least 2 texels wide (narrower ones
    deposit where the raster path draws nothing, issue 36). Waits for the GPU (a readback): for measurement, not for a frame."""
    t, c = technique, CONSTANTS
    program = t.shaders.compute("shadows/psm/voxelize.comp", defines={**t.layout.defines, "PSM_COUNT_SPLATS": 1}).program
    counts = t.ctx.buffer(bytes(4 * len(SPLAT_COUNTS)))
    try:
        t.params.bind()
        t.volume.bind()
        particles_buffer.bind_to_storage_buffer(c["PSM_PARTICLES_BUFFER"])
        counts.bind_to_storage_buffer(c["PSM_SPLAT_COUNTS_BUFFER"])
        write_uniform(program, "u_count", int(count))
        if count:
            program.run(*grid(count), 1)
        t.ctx.memory_barrier(t.ctx.BUFFER_UPDATE_BARRIER_BIT)
        values = np.frombuffer(counts.read(), np.uint32)
    finally:
        counts.release()
    return {name: int(v) for name, v in zip(SPLAT_COUNTS, values)}
