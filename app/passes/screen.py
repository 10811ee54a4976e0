"""The two paths of a full-screen pass (issue 16 item 4), chosen per pass by a setting
(render.composite_path, render.output_path):

  fragment  a triangle over the target framebuffer (shaders/common/fullscreen.vert), one
            fragment per pixel: the way the talk's passes run;
  compute   one invocation per pixel in work groups of render.screen_group_shape, storing to the
            target texture as an image (shaders/scene/screen_compute.glsl); on the H100, where
            few units rasterize, compute formulations of full-screen work have been the faster
            (docs/benchmarks.md, run 3: the same AO arithmetic ~10x).

Both paths of a pass run one shader body, ``vec4 <pass>_pixel(ivec2 p)`` in
shaders/scene/<pass>.glsl, which fetches its inputs by pixel; <pass>.frag and <pass>.comp only
call it. Which path is faster at equal output is measured by ``psmlab bench --suite screen``
(app/bench/screen.py); each setting's default is fragment until that run on the H100 decides.
"""
from __future__ import annotations

import moderngl

from app.gpu.interface import GlslConstants
from app.gpu.limits import cover
from app.gpu.state import Drawables, PipelineState
from app.settings import SCHEMA_BY_KEY
from app.ssao.params import parse_group_shape

PATHS = SCHEMA_BY_KEY["render.composite_path"].choices  # the same for render.output_path
GROUP_SHAPES = SCHEMA_BY_KEY["render.screen_group_shape"].choices  # W x H invocations

CONSTANTS = GlslConstants("scene/screen.glsl", {
    "SCREEN_IMAGE_OUT": 0,  # image unit of the compute path's target
}, doc="app/passes/screen.py")

# After a compute path's imageStores, what reads its target: the particles blend into the HDR
# image through a framebuffer, the output pass, the debug views and the UI fetch it as a
# texture, captures read it back (glGetTexImage: TEXTURE_UPDATE; glReadPixels: FRAMEBUFFER),
# other compute passes load it. No pixel-buffer object ever reads it: no PIXEL_BUFFER bit.
BARRIER = (moderngl.FRAMEBUFFER_BARRIER_BIT | moderngl.TEXTURE_FETCH_BARRIER_BIT | moderngl.TEXTURE_UPDATE_BARRIER_BIT
           | moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT)


def group_shape(settings) -> tuple[int, int]:
    """The work group (W, H) of every full-screen compute path: render.screen_group_shape."""
    return parse_group_shape(settings["render.screen_group_shape"])


def screen_compute(shaders, comp: str, settings, defines: dict | None = None, includes: dict | None = None):
    """A full-screen compute shader's program handle, its work group injected as SCREEN_GROUP_X
    and SCREEN_GROUP_Y from ``settings`` (the numbers ``dispatch_screen`` covers the image with)."""
    gx, gy = group_shape(settings)
    return shaders.compute(comp, defines={**(defines or {}), "SCREEN_GROUP_X": gx, "SCREEN_GROUP_Y": gy}, includes=includes)


def dispatch_screen(handle, size, settings) -> None:
    """One invocation per pixel of an image of ``size``, in the work groups of ``settings``."""
    handle.program.run(*cover(size, group_shape(settings)), 1)


class ScreenPath:
    """The programs and the draw or dispatch of one full-screen pass: its fragment shader
    ``frag`` and compute shader ``comp`` (named in full, so a search for a shader's file finds
    its user), its path read from the setting ``path_key``."""

    def __init__(self, ctx: moderngl.Context, shaders, frag: str, comp: str, path_key: str):
        self.ctx, self.shaders, self.frag, self.comp, self.path_key = ctx, shaders, frag, comp, path_key
        self.drawables = Drawables(ctx)

    def compute(self, settings) -> bool:
        return settings[self.path_key] == "compute"

    def program(self, settings, includes: dict | None = None):
        """The pass's program handle for the path ``settings`` select (the technique's
        ``includes`` where the shader samples the particle shadow)."""
        if self.compute(settings):
            return screen_compute(self.shaders, self.comp, settings, includes=includes)
        return self.shaders.program("common/fullscreen.vert", self.frag, includes=includes)

    def fill(self, settings, handle, image: moderngl.Texture, fbo: moderngl.Framebuffer, state: PipelineState) -> None:
        """Every pixel of ``image`` (the only colour attachment of ``fbo``) from ``handle``."""
        if not self.compute(settings):
            state.target(fbo)
            self.drawables.render(handle, vertices=3)
            return
        image.bind_to_image(CONSTANTS["SCREEN_IMAGE_OUT"], read=False, write=True)
        dispatch_screen(handle, image.size, settings)
        self.ctx.memory_barrier(BARRIER)

    def release(self) -> None:
        self.drawables.release()
