"""Any technique's particle_transmittance() at arbitrary world points, on the GPU, through the
GLSL the receivers use (shaders/shadows/sample_points.comp includes the frame's binding as
shadows/technique.glsl): what the exact float64 reference (app/reference/transmittance.py) is
compared with, by the tests, ``psmlab transmittance``, the accuracy tables and the bench."""
from __future__ import annotations

import numpy as np

from app.errors import GpuError, PsmlabError
from app.gpu.interface import GlslConstants
from app.gpu.limits import grid
from app.gpu.programs import ShaderLibrary
from app.gpu.uniforms import write_uniform
from app.particles.bindings import MIB, max_storage_block_bytes
from app.particles.bounds import ParticleBoundsPass
from app.renderer import Renderer
from app.shadows.passes import ParticleShadowPass

CONSTANTS = GlslConstants("shadows/sampling.glsl", {
    "SAMPLE_POINTS_GROUP": 64,   # points per work group
    "SAMPLE_POINTS_BUFFER": 0,   # storage buffer of vec4 world points
    "SAMPLE_RESULT_BUFFER": 1,   # storage buffer of float transmittances
}, doc="app/shadows/sampling.py")


POINT_BYTES = 16  # one vec4 per point
FLOAT32_MAX = float(np.finfo(np.float32).max)


def sample_groups(count: int) -> tuple[int, int, int]:
    """The (x, y, z) work groups sample_points.comp runs for ``count`` points: a 2-D grid, as
    past 65535 groups (4,194,240 points) a 1-D dispatch is over GL_MAX_COMPUTE_WORK_GROUP_COUNT
    and runs nothing at all (every transmittance read back 0)."""
    return (*grid(-(-int(count) // CONSTANTS["SAMPLE_POINTS_GROUP"])), 1)


def sample_points(source, points) -> np.ndarray:
    """(M,) float64 particle_transmittance() at world ``points`` (M,3), from the last frame of a
    Renderer (or from a Frame), through the same GLSL function the receivers use."""
    frame = source.last_frame if hasattr(source, "last_frame") else source
    if frame is None:
        raise PsmlabError("sample_points: render a frame first")
    pts = np.asarray(points, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or not np.isfinite(pts).all():
        raise PsmlabError(f"points: expected an (M, 3) array of finite numbers, got shape {pts.shape}")
    if not (np.abs(pts) <= FLOAT32_MAX).all():
        raise PsmlabError(f"points: coordinates beyond float32's range (|x| <= {FLOAT32_MAX:.4g}), which the GPU reads")
    m = len(pts)
    if m == 0:
        return np.zeros(0)
    ctx = frame.ctx
    limit = max_storage_block_bytes(ctx)
    if limit and m * POINT_BYTES > limit:  # a shader would see only the first points of the buffer
        raise GpuError(f"points: {m} points are {m * POINT_BYTES / MIB:.0f} MiB of vec4, over this GPU's largest "
                       f"storage block ({limit / MIB:.0f} MiB, GL_MAX_SHADER_STORAGE_BLOCK_SIZE): at most "
                       f"{limit // POINT_BYTES} points a call")
    shaders = getattr(source, "shaders", None)
    own = shaders is None
    if own:
        shaders = ShaderLibrary(ctx)
    data = np.zeros((m, 4), np.float32)
    data[:, :3] = pts
    point_buf = ctx.buffer(data.tobytes())
    out_buf = ctx.buffer(reserve=4 * m)
    try:
        binding = frame["particle_shadow"]
        program = shaders.compute("shadows/sample_points.comp", includes=binding.includes).program
        binding.bind(program, 0)
        write_uniform(program, "u_count", m)
        point_buf.bind_to_storage_buffer(CONSTANTS["SAMPLE_POINTS_BUFFER"])
        out_buf.bind_to_storage_buffer(CONSTANTS["SAMPLE_RESULT_BUFFER"])
        program.run(*sample_groups(m))
        ctx.memory_barrier(ctx.BUFFER_UPDATE_BARRIER_BIT)  # read back, then released: no shader reads it
        return np.frombuffer(out_buf.read(), np.float32).astype(np.float64)
    finally:
        point_buf.release()
        out_buf.release()
        if own:
            shaders.release()


def sample_transmittance(ctx, scene, settings, points, stats: dict | None = None) -> np.ndarray:
    """One frame of the particle-shadow pass alone (the technique psm.mode names), then
    particle_transmittance() at ``points`` (with the bounds pass, whose extremes the PSM's fit
    reads); ``stats`` (a dict) gets the frame's stats (its psm.memory_bytes)."""
    renderer = Renderer(ctx, scene, settings, pipeline=[ParticleBoundsPass, ParticleShadowPass])
    try:
        renderer.render()
        if stats is not None:
            stats.update(renderer.last_frame.stats)
        return sample_points(renderer, points)
    finally:
        renderer.release()
