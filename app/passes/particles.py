"""Particles: soft discs facing the viewer, sorted back to front, alpha-blended over the HDR
scene and lit by the sun through the particle shadow (self-shadowing).

Two timed steps: particles.sort, the GPU radix sort of view depth (app/particles/sort.py) into
the uint32 element buffer the draw uses, over the depth range of frame['particles.bounds'];
and particles.draw. No per-particle data passes through the CPU.
"""
from __future__ import annotations

import numpy as np

from app.frame import Frame, Pass
from app.gpu.state import ALPHA_BLEND, Drawables, PipelineState
from app.gpu.uniforms import write_uniform
from app.particles.sort import GpuSort


class ParticlesPass(Pass):
    name = "particles"
    reads = ("particles.buffer", "particles.bounds", "hdr.fbo", "shadow.depth", "scene.light", "particle_shadow")
    writes = ("hdr",)
    # Depth-tested against the opaque depth, not written: particles are blended back to front.
    state = PipelineState(depth_test=True, depth_write=False, blend=ALPHA_BLEND)
    times_own_steps = True

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.drawables = Drawables(ctx)
        self.sorter = GpuSort(ctx, shaders)

    def needed(self, frame: Frame) -> bool:
        return frame.particles.count > 0

    def execute(self, frame: Frame):
        n = frame.particles.count
        view = frame.camera.view
        with frame.step("particles.sort"):
            self.sorter.sort(frame["particles.buffer"], n, frame["particles.bounds"],
                             np.asarray(view, np.float32)[:3, 2])
        frame.stats["particles.sort_bytes"] = self.sorter.memory_bytes()
        with frame.step("particles.draw"):
            self._draw(frame, n, view)

    def _draw(self, frame: Frame, n: int, view):
        ctx = self.ctx
        shadow = frame["particle_shadow"]
        handle = self.shaders.program("scene/particle.vert", "scene/particle.frag", "scene/particle.geom",
                                      defines={"PSM_FETCH_PER_PARTICLE": int(frame.settings["psm.fetch"] == "particle")},
                                      includes=shadow.includes)
        p = handle.program
        self.state.target(frame["hdr.fbo"])
        frame["shadow.depth"].use(0)
        write_uniform(p, "u_shadow_map", 0)
        shadow.bind(p, 1)
        write_uniform(p, "u_ps_is_particle", 1)  # the external map must not self-shadow (shadows/external/sample.glsl)
        frame["scene.light"].bind()
        # Rows of the view's rotation part are the camera axes (row-vector layout: columns).
        write_uniform(p, "u_cam_right", tuple(float(x) for x in view[:3, 0]))
        write_uniform(p, "u_cam_up", tuple(float(x) for x in view[:3, 1]))
        write_uniform(p, "u_view_proj", frame.camera.view_proj)
        write_uniform(p, "u_lit", int(frame.settings["particles.lit"]))
        self.drawables.render(handle, ctx.POINTS, vertices=n,
                              content=[(frame["particles.buffer"], "4f 4f", "in_position_radius", "in_color_alpha")],
                              index_buffer=self.sorter.index)

    def release(self):
        self.drawables.release()
        self.sorter.release()
