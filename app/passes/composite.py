"""Lighting of the opaque receivers into the HDR buffer: sun x opaque shadow x particle shadow,
plus sky ambient x SSAO."""
from __future__ import annotations

from app.passes.base import Frame, Pass, Resources, fullscreen_triangle, write_uniform


class CompositePass(Pass):
    name = "composite"
    reads = ("gbuffer.normal", "gbuffer.albedo", "gbuffer.position", "shadow.depth", "shadow.matrix", "particle_shadow", "ao")
    writes = ("hdr",)

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.program = shaders.program("common/fullscreen.vert", "scene/composite.frag")
        self.res = Resources()
        self.vao = None
        self._gen = None

    def execute(self, frame: Frame):
        ctx = self.ctx
        if self.res.stale(frame.size):
            self.res.reset(frame.size)
            self.hdr = self.res.keep(ctx.texture(frame.size, 4, dtype="f2"))
            self.hdr.repeat_x = self.hdr.repeat_y = False
            # Particles depth-test against the opaque depth, so it is attached here too (read-only use).
            self._depth_key = None
        depth = frame["gbuffer.depth"]
        if getattr(self, "_depth_key", None) != id(depth):
            if getattr(self, "fbo", None) is not None:
                self.fbo.release()
            self.fbo = ctx.framebuffer([self.hdr], depth_attachment=depth)
            self._depth_key = id(depth)
        if self._gen != self.program.generation:
            if self.vao is not None:
                self.vao.release()
            self.vao = fullscreen_triangle(ctx, self.program.program)
            self._gen = self.program.generation
        p = self.program.program
        self.fbo.use()
        ctx.disable(ctx.DEPTH_TEST | ctx.BLEND)
        frame["gbuffer.normal"].use(0)
        frame["gbuffer.albedo"].use(1)
        frame["gbuffer.position"].use(2)
        frame["ao"].use(3)
        frame["shadow.depth"].use(4)
        for name, unit in (("u_normal", 0), ("u_albedo", 1), ("u_position", 2), ("u_ao", 3), ("u_shadow_map", 4)):
            write_uniform(p, name, unit)
        frame["particle_shadow"].bind(p, 5)
        set_light_uniforms(p, frame)
        write_uniform(p, "u_eye", tuple(float(x) for x in frame.camera.eye))
        self.vao.render(vertices=3)
        frame["hdr"] = self.hdr
        frame["hdr.fbo"] = self.fbo

    def release(self):
        if self.vao is not None:
            self.vao.release()
        if getattr(self, "fbo", None) is not None:
            self.fbo.release()
            self.fbo = None
        self.res.release()


def set_light_uniforms(program, frame: Frame):
    s = frame.settings
    write_uniform(program, "u_light_dir", tuple(float(x) for x in frame.light_dir))
    write_uniform(program, "u_light_color", tuple(float(x) for x in frame.scene.light.color))
    write_uniform(program, "u_light_intensity", float(s["light.intensity"]))
    write_uniform(program, "u_ambient", float(s["light.ambient"]))
    write_uniform(program, "u_shadow_matrix", frame["shadow.matrix"])
    write_uniform(program, "u_shadow_bias", shadow_bias(frame))


def shadow_bias(frame: Frame) -> float:
    """Normal-offset bias of about one shadow-map texel in world units."""
    lo, hi = frame.scene.receiver_bounds()
    extent = float(max(hi - lo)) or 1.0
    return 1.5 * extent / frame.settings["render.shadow_map_size"]
