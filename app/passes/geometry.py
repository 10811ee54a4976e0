"""Opaque geometry: the G-buffer (linear depth, normals, albedo, world position) of the receivers."""
from __future__ import annotations

from app.frame import Frame, Pass, Resources
from app.gpu.state import OPAQUE_CULLED, Drawables
from app.gpu.uniforms import write_uniform


class GeometryPass(Pass):
    name = "geometry"
    reads = ("scene.mesh",)
    writes = ("gbuffer.depth", "gbuffer.linear_depth", "gbuffer.normal", "gbuffer.albedo", "gbuffer.position")
    state = OPAQUE_CULLED

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.program = shaders.program("scene/mesh.vert", "scene/gbuffer.frag")
        self.res = Resources()
        self.drawables = Drawables(ctx)

    def _allocate(self, size):
        ctx = self.ctx
        self.res.reset(size)
        self.depth = self.res.keep(ctx.depth_texture(size))
        self.linear_depth = self.res.keep(ctx.texture(size, 1, dtype="f4"))
        self.normal = self.res.keep(ctx.texture(size, 4, dtype="f2"))
        self.albedo = self.res.keep(ctx.texture(size, 4))
        self.position = self.res.keep(ctx.texture(size, 4, dtype="f4"))
        for t in (self.linear_depth, self.normal, self.albedo, self.position):
            t.filter = (ctx.NEAREST, ctx.NEAREST)
            t.repeat_x = t.repeat_y = False
        self.fbo = self.res.keep(ctx.framebuffer(
            color_attachments=[self.linear_depth, self.normal, self.albedo, self.position], depth_attachment=self.depth))

    def execute(self, frame: Frame):
        if self.res.stale(frame.size):
            self._allocate(frame.size)
        self.state.target(self.fbo)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        p = self.program.program
        write_uniform(p, "u_view_proj", frame.camera.view_proj)
        write_uniform(p, "u_view", frame.camera.view)
        self.drawables.render(self.program, content=[(frame["scene.mesh"], "3f 3f 3f", "in_position", "in_normal", "in_albedo")])
        frame["gbuffer.depth"] = self.depth
        frame["gbuffer.linear_depth"] = self.linear_depth
        frame["gbuffer.normal"] = self.normal
        frame["gbuffer.albedo"] = self.albedo
        frame["gbuffer.position"] = self.position

    def release(self):
        self.drawables.release()
        self.res.release()
