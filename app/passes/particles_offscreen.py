"""Off-screen low-resolution particles (Cantlay, "High-Speed, Off-Screen Particles", GPU Gems 3
ch. 23) for particles.resolution = half / quarter: the targets and the two full-screen steps
around the particle draw of app/passes/particles.py, which draws with the same shaders.

- ``particles.downsample_depth``: per low-res tile (factor x factor full-res pixels; the low-res
  size is iDivUp(size, factor)) the NEAREST opaque depth into the low-res depth attachment, and
  the (min, max) view depth into an RG32F texture. Nearest, not farthest: a particle fragment
  that passes the low-res depth test then lies in front of every opaque surface of its tile, so
  particles behind opaque geometry stay hidden (no halo over a foreground edge). What it costs
  is particles missing in the farther pixels of a tile that straddles a depth edge; the upsample
  handles those pixels (below). Cantlay discusses the point-sampled, min and max choices; with
  max (farthest) the particles bleed over the near side of every edge.
- the draw (app/passes/particles.py) blends premultiplied into (colour C, transmittance T),
  cleared to (0, 0, 0, 1): C' = a c + (1 - a) C, T' = (1 - a) T, so that C + T hdr is the
  full-res back-to-front blend over hdr.
- ``particles.upsample``: hdr = hdr * T + C, with the depth-aware mixed-resolution upsample of
  shaders/scene/particles_upsample.frag: bilinear over the taps whose depth agrees with the
  full-res pixel's, the nearest-depth tap where none does.
- ``particles.edge_refine`` (particles.edge_refine = true): the full-res pixels next to a
  depth-edge tile are left out of the upsample and get the particles re-drawn at full
  resolution (discarded elsewhere), which is the full-res draw's own result there.

The depth-edge rule (PARTICLES_EDGE_RELATIVE) is shared with GLSL and with the error metric of
app/passes/particles_error.py.
"""
from __future__ import annotations

import moderngl
import numpy as np

from app.frame import Frame, Resources
from app.gpu.interface import GlslConstants
from app.gpu.state import Drawables, PipelineState
from app.gpu.uniforms import write_uniform
from app.passes.screen import BARRIER as SCREEN_BARRIER, CONSTANTS as SCREEN, dispatch_screen, screen_compute

RESOLUTION_FACTORS = {"full": 1, "half": 2, "quarter": 4}
# A tile whose opaque view depths spread by more than this share of the nearest is a depth edge.
PARTICLES_EDGE_RELATIVE = 0.1
GLSL = GlslConstants("scene/particles_offscreen.glsl", {"PARTICLES_EDGE_RELATIVE": PARTICLES_EDGE_RELATIVE},
                     doc="app/passes/particles_offscreen.py")

# Writes nearest depth through gl_FragDepth: the depth test must be on for the write (GL), and
# compares with <= so that a sky tile (depth 1.0 = the cleared value) still writes its colours.
DOWNSAMPLE_STATE = PipelineState(depth_test=True, depth_write=True)
# Premultiplied (colour, transmittance): rgb = a c + (1 - a) C, alpha = (1 - a) T.
LOWRES_DRAW_STATE = PipelineState(depth_test=True, depth_write=False,
                                  blend=(moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA,
                                         moderngl.ZERO, moderngl.ONE_MINUS_SRC_ALPHA))
# hdr.rgb = C + T hdr.rgb; hdr's alpha is kept.
UPSAMPLE_STATE = PipelineState(blend=(moderngl.ONE, moderngl.SRC_ALPHA, moderngl.ZERO, moderngl.ONE))


def lowres_size(size, factor: int) -> tuple[int, int]:
    """iDivUp: every full-res pixel lies in a tile."""
    return (-(-int(size[0]) // factor), -(-int(size[1]) // factor))


def lowres_view_proj(view_proj: np.ndarray, size, factor: int) -> np.ndarray:
    """view_proj followed by the clip-space scale that maps the full-res image onto the first
    size/(low size * factor) of the low-res viewport, so that low-res texel t is centred on
    full-res pixel (t + 0.5) * factor also when the size is not a multiple of the factor."""
    low = lowres_size(size, factor)
    sx, sy = size[0] / (low[0] * factor), size[1] / (low[1] * factor)
    # Row-vector layout: clip' = clip @ m, x' = sx x + (sx - 1) w (NDC -1 stays at -1).
    m = np.array([[sx, 0, 0, 0], [0, sy, 0, 0], [0, 0, 1, 0], [sx - 1, sy - 1, 0, 1]], np.float64)
    return (np.asarray(view_proj, np.float64) @ m).astype(np.float32)


class OffscreenParticles:
    """The low-res targets of one (size, factor) and the downsample and upsample steps."""

    def __init__(self, ctx: moderngl.Context, shaders):
        self.ctx = ctx
        self.shaders = shaders
        self.res = Resources()
        self.drawables = Drawables(ctx)
        # gbuffer.depth is read as values: a sampler without compare mode, bound only for the step.
        self.depth_sampler = ctx.sampler(filter=(moderngl.NEAREST, moderngl.NEAREST), compare_func="",
                                         repeat_x=False, repeat_y=False)
        self.factor = 1

    def targets(self, size, factor: int) -> None:
        """(Re)make the low-res targets when the size or the factor changed."""
        self.factor = factor
        if not self.res.stale((tuple(size), factor)):
            return
        self.res.reset((tuple(size), factor))
        low = lowres_size(size, factor)
        ctx = self.ctx
        self.minmax = self.res.keep(ctx.texture(low, 2, dtype="f4"))
        self.particles = self.res.keep(ctx.texture(low, 4, dtype="f2"))
        self.depth = self.res.keep(ctx.depth_texture(low))
        for t in (self.minmax, self.particles):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
            t.repeat_x = t.repeat_y = False
        self.downsample_fbo = self.res.keep(ctx.framebuffer([self.minmax, self.particles], depth_attachment=self.depth))
        self.draw_fbo = self.res.keep(ctx.framebuffer([self.particles], depth_attachment=self.depth))

    def release_targets(self) -> None:
        """Back to the full-res draw: the low-res targets are not kept."""
        if self.res.key is not None:
            self.res.release()

    def memory_bytes(self) -> int:
        if self.res.key is None:
            return 0
        w, h = self.minmax.size
        return w * h * (8 + 8 + 4)

    def downsample(self, frame: Frame) -> None:
        handle = self.shaders.program("common/fullscreen.vert", "scene/particles_downsample.frag")
        p = handle.program
        DOWNSAMPLE_STATE.apply(self.ctx)
        DOWNSAMPLE_STATE.target(self.downsample_fbo)
        self.downsample_fbo.clear(depth=1.0)
        self.ctx.depth_func = "<="
        frame["gbuffer.depth"].use(0)
        self.depth_sampler.use(0)
        frame["gbuffer.linear_depth"].use(1)
        self._common_uniforms(p, frame)
        write_uniform(p, "u_depth", 0)
        self.drawables.render(handle, vertices=3)
        self.depth_sampler.clear(0)
        self.ctx.depth_func = "<"

    def upsample(self, frame: Frame, edge_refine: bool) -> None:
        """hdr = hdr * T + C on the path particles.upsample_path selects: a blended full-screen
        triangle, or a compute dispatch that applies it to the HDR image in place."""
        defines = {"PARTICLES_EDGE_REFINE": int(edge_refine)}
        compute = frame.settings["particles.upsample_path"] == "compute"
        if compute:
            handle = screen_compute(self.shaders, "scene/particles_upsample.comp", frame.settings, defines)
        else:
            handle = self.shaders.program("common/fullscreen.vert", "scene/particles_upsample.frag", defines=defines)
        p = handle.program
        self.particles.use(0)
        self.minmax.use(2)
        frame["gbuffer.linear_depth"].use(1)
        self._common_uniforms(p, frame)
        write_uniform(p, "u_lowres_particles", 0)
        write_uniform(p, "u_lowres_minmax", 2)
        if not compute:
            UPSAMPLE_STATE.apply(self.ctx)
            UPSAMPLE_STATE.target(frame["hdr.fbo"])
            self.drawables.render(handle, vertices=3)
            return
        hdr = frame["hdr"]
        hdr.bind_to_image(SCREEN["SCREEN_IMAGE_OUT"], read=True, write=True)
        dispatch_screen(handle, hdr.size, frame.settings)
        self.ctx.memory_barrier(SCREEN_BARRIER)  # the edge re-draw blends into it, the output reads it

    def _common_uniforms(self, p, frame: Frame) -> None:
        write_uniform(p, "u_linear_depth", 1)
        write_uniform(p, "u_factor", int(self.factor))
        write_uniform(p, "u_far", float(frame.camera.far))

    def release(self) -> None:
        self.drawables.release()
        self.depth_sampler.release()
        self.res.release()
