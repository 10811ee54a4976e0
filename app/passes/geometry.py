"""Opaque geometry: the G-buffer (linear depth, normals, albedo, world position) of the receivers.

render.gbuffer_path picks how (issue 16 item 4, "the G-buffer if it can be"):
  fragment  the receivers' mesh rasterized into the four targets at once (36 bytes a pixel
            through the raster back end, 16 of them an RGBA32F position)
  compute   a visibility buffer (Burns & Hunt, "The Visibility Buffer", JCGT 2013): the same draw
            writes the depth and one float per pixel, the index of the triangle that covers it
            (shaders/scene/visibility.frag); then one invocation per pixel, in work groups of
            render.screen_group_shape, intersects its ray with that triangle and stores the four
            targets as images (shaders/scene/gbuffer.comp). Coverage and depth are the
            rasterizer's, so the two paths differ only by rounding of the interpolated values;
            `psmlab bench --suite screen` measures both (time, and the image against fragment's).
Both write a texel through shaders/scene/gbuffer_texel.glsl.
"""
from __future__ import annotations

import moderngl

from app.errors import GpuError
from app.frame import Frame, Pass, Resources
from app.gpu.interface import GlslConstants
from app.gpu.state import OPAQUE_CULLED, Drawables
from app.gpu.uniforms import write_uniform
from app.meshes import VERTEX_FLOATS
from app.passes.screen import dispatch_screen, screen_compute

CONSTANTS = GlslConstants("scene/gbuffer_constants.glsl", {
    "GBUFFER_VISIBILITY_UNIT": 0,    # texture unit of the visibility buffer (gbuffer.comp)
    "GBUFFER_MESH_BUFFER": 0,        # storage binding of the receivers' vertices
    "GBUFFER_VERTEX_FLOATS": VERTEX_FLOATS,
    "GBUFFER_IMAGE_LINEAR_DEPTH": 0,
    "GBUFFER_IMAGE_NORMAL": 1,
    "GBUFFER_IMAGE_ALBEDO": 2,
    "GBUFFER_IMAGE_POSITION": 3,
}, doc="app/passes/geometry.py")
MAX_TRIANGLES = 1 << 24  # a triangle index + 1 is exact in the visibility buffer's float below this
# After gbuffer.comp's stores: the G-buffer is sampled (SSAO, composite, particles, debug views),
# loaded by compute passes, and read back (captures: glGetTexImage).
BARRIER = moderngl.TEXTURE_FETCH_BARRIER_BIT | moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT | moderngl.TEXTURE_UPDATE_BARRIER_BIT


def check_triangles(mesh) -> None:
    """Refuse, before drawing, a mesh whose triangle indices the visibility buffer cannot hold."""
    triangles = mesh.size // (4 * VERTEX_FLOATS * 3)
    if triangles >= MAX_TRIANGLES:
        raise GpuError(f"render.gbuffer_path=compute: the receivers' mesh has {triangles} triangles; the visibility "
                       f"buffer names at most {MAX_TRIANGLES - 1} (use render.gbuffer_path=fragment)")


class GeometryPass(Pass):
    name = "geometry"
    reads = ("scene.mesh",)
    # gbuffer.visibility (render.gbuffer_path=compute only): each pixel's triangle index + 1, for its debug view
    writes = ("gbuffer.depth", "gbuffer.linear_depth", "gbuffer.normal", "gbuffer.albedo", "gbuffer.position",
              "gbuffer.visibility")
    state = OPAQUE_CULLED

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.program = shaders.program("scene/mesh.vert", "scene/gbuffer.frag")
        self.visibility_program = shaders.program("scene/mesh.vert", "scene/visibility.frag")
        self.res = Resources()       # the G-buffer itself, by size
        self.path_res = Resources()  # what one path draws into, by (size, path)
        self.drawables = Drawables(ctx)

    def _allocate(self, size):
        ctx = self.ctx
        self.res.reset(size)
        self.depth = self.res.keep(ctx.depth_texture(size))
        self.linear_depth = self.res.keep(ctx.texture(size, 1, dtype="f4"))
        self.normal = self.res.keep(ctx.texture(size, 4, dtype="f2"))
        self.albedo = self.res.keep(ctx.texture(size, 4))
        self.position = self.res.keep(ctx.texture(size, 4, dtype="f4"))
        for t in self.targets:
            t.filter = (ctx.NEAREST, ctx.NEAREST)
            t.repeat_x = t.repeat_y = False

    @property
    def targets(self) -> tuple:
        return (self.linear_depth, self.normal, self.albedo, self.position)

    def _allocate_path(self, size, path: str):
        ctx = self.ctx
        self.path_res.reset((size, path))
        if path == "fragment":
            self.fbo = self.path_res.keep(ctx.framebuffer(color_attachments=list(self.targets), depth_attachment=self.depth))
            return
        self.visibility = self.path_res.keep(ctx.texture(size, 1, dtype="f4"))
        self.visibility.filter = (ctx.NEAREST, ctx.NEAREST)
        self.fbo = self.path_res.keep(ctx.framebuffer(color_attachments=[self.visibility], depth_attachment=self.depth))

    def execute(self, frame: Frame):
        path = frame.settings["render.gbuffer_path"]
        mesh = frame["scene.mesh"]
        if path == "compute":
            check_triangles(mesh)
        if self.res.stale(frame.size):
            self.path_res.release()  # its framebuffer holds the old depth
            self._allocate(frame.size)
        if self.path_res.stale((frame.size, path)):
            self._allocate_path(frame.size, path)
        handle = self.program if path == "fragment" else self.visibility_program
        self.state.target(self.fbo)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        p = handle.program
        write_uniform(p, "u_view_proj", frame.camera.view_proj)
        write_uniform(p, "u_view", frame.camera.view)
        layout = (mesh, "3f 3f 3f", "in_position", "in_normal", "in_albedo") if path == "fragment" else \
            (mesh, "3f 3x4 3x4", "in_position")  # the visibility draw needs positions only
        self.drawables.render(handle, content=[layout])
        if path == "compute":
            self._resolve(frame, mesh)
            frame["gbuffer.visibility"] = self.visibility
        frame["gbuffer.depth"] = self.depth
        frame["gbuffer.linear_depth"] = self.linear_depth
        frame["gbuffer.normal"] = self.normal
        frame["gbuffer.albedo"] = self.albedo
        frame["gbuffer.position"] = self.position

    def _resolve(self, frame: Frame, mesh) -> None:
        """gbuffer.comp: every pixel's texel from the triangle the visibility buffer names."""
        c = CONSTANTS
        handle = screen_compute(self.shaders, "scene/gbuffer.comp", frame.settings)
        p = handle.program
        cam = frame.camera
        write_uniform(p, "u_inv_view_proj", cam.inv_view_proj)
        write_uniform(p, "u_view", cam.view)
        write_uniform(p, "u_eye", tuple(float(x) for x in cam.eye))
        write_uniform(p, "u_size", tuple(frame.size))
        write_uniform(p, "u_visibility", c["GBUFFER_VISIBILITY_UNIT"])
        self.visibility.use(c["GBUFFER_VISIBILITY_UNIT"])
        mesh.bind_to_storage_buffer(c["GBUFFER_MESH_BUFFER"])
        for name, tex in zip(("LINEAR_DEPTH", "NORMAL", "ALBEDO", "POSITION"), self.targets):
            tex.bind_to_image(c[f"GBUFFER_IMAGE_{name}"], read=False, write=True)
        dispatch_screen(handle, frame.size, frame.settings)
        self.ctx.memory_barrier(BARRIER)

    def release(self):
        self.drawables.release()
        self.path_res.release()
        self.res.release()
