"""Particles: soft discs facing the viewer, sorted back to front, alpha-blended over the HDR
scene and lit by the sun through the particle shadow (self-shadowing).

Sorting is a numpy argsort of view depth on the CPU, uploaded as an index buffer; see
docs/benchmarks.md for its cost at 1M particles.
"""
from __future__ import annotations

import numpy as np

from app.frame import Frame, Pass
from app.gpu.state import ALPHA_BLEND, Drawables, PipelineState
from app.gpu.uniforms import write_uniform


class ParticlesPass(Pass):
    name = "particles"
    reads = ("particles.buffer", "hdr.fbo", "shadow.depth", "scene.light", "particle_shadow")
    writes = ("hdr",)
    # Depth-tested against the opaque depth, not written: particles are blended back to front.
    state = PipelineState(depth_test=True, depth_write=False, blend=ALPHA_BLEND)

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.drawables = Drawables(ctx)
        self.index_buffer = None

    def needed(self, frame: Frame) -> bool:
        return frame.particles.count > 0

    def execute(self, frame: Frame):
        ctx = self.ctx
        shadow = frame["particle_shadow"]
        handle = self.shaders.program("scene/particle.vert", "scene/particle.frag", "scene/particle.geom",
                                      defines={"PSM_FETCH_PER_PARTICLE": int(frame.settings["psm.fetch"] == "particle")},
                                      includes=shadow.includes)
        n = frame.particles.count
        data = back_to_front(frame.particles.position_axes(), frame.camera.view)
        if self.index_buffer is None or self.index_buffer.size < data.nbytes:
            if self.index_buffer is not None:
                self.index_buffer.release()
            self.index_buffer = ctx.buffer(reserve=max(data.nbytes, 4096), dynamic=True)
        self.index_buffer.write(data)
        p = handle.program
        self.state.target(frame["hdr.fbo"])
        frame["shadow.depth"].use(0)
        write_uniform(p, "u_shadow_map", 0)
        shadow.bind(p, 1)
        write_uniform(p, "u_ps_is_particle", 1)  # the external map must not self-shadow (shadows/external/sample.glsl)
        frame["scene.light"].bind()
        view = frame.camera.view
        # Rows of the view's rotation part are the camera axes (row-vector layout: columns).
        write_uniform(p, "u_cam_right", tuple(float(x) for x in view[:3, 0]))
        write_uniform(p, "u_cam_up", tuple(float(x) for x in view[:3, 1]))
        write_uniform(p, "u_view_proj", frame.camera.view_proj)
        write_uniform(p, "u_lit", int(frame.settings["particles.lit"]))
        self.drawables.render(handle, ctx.POINTS, vertices=n,
                              content=[(frame["particles.buffer"], "4f 4f", "in_position_radius", "in_color_alpha")],
                              index_buffer=self.index_buffer)

    def release(self):
        self.drawables.release()
        if self.index_buffer is not None:
            self.index_buffer.release()
        self.index_buffer = None


def back_to_front(axes: np.ndarray, view: np.ndarray) -> np.ndarray:
    """uint32 indices of particles from farthest to nearest along the view direction; ``axes``
    is (3, N), the particles' positions per axis (Particles.position_axes()).

    Depth is quantized to 16 bits and radix-sorted (numpy's stable sort of uint16): at 1M
    particles about 6x faster than an argsort of floats, and 1/65536 of the depth range is far
    below what blending order can show.
    """
    # View-space z (row-vector layout): z = p . view[:3, 2]; farther is more negative.
    axis = view[:3, 2].astype(np.float32)
    x, y, z = axes
    if len(x) == 0:
        return np.zeros(0, np.uint32)
    depth = np.multiply(x, axis[0])  # x a0 + y a1 + z a2, in this order, in place
    term = np.multiply(y, axis[1])
    depth += term
    depth += np.multiply(z, axis[2], out=term)
    lo, hi = float(depth.min()), float(depth.max())
    scale = 65535.0 / (hi - lo) if hi > lo else 0.0
    depth -= lo
    depth *= scale
    return np.argsort(depth.astype(np.uint16), kind="stable").astype(np.uint32)
