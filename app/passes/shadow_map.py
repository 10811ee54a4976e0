"""Opaque shadow map: depth of the receivers seen from the directional light.

The orthographic light frustum is fitted to the receivers and the particles, so shadows of
boxes on the ground and of the ground on particles below it are both covered.
"""
from __future__ import annotations

import numpy as np

from app import math3d
from app.frame import Frame, Pass, Resources
from app.gpu.state import OPAQUE, Drawables
from app.gpu.uniforms import write_uniform
from app.passes.lighting import LightBlock


IDENTITY = np.eye(4, dtype=np.float32)
IDENTITY.flags.writeable = False


class ShadowMapPass(Pass):
    name = "shadow_map"
    reads = ("scene.mesh",)
    writes = ("shadow.depth", "shadow.matrix", "scene.light")
    state = OPAQUE
    sized_by = ("render.shadow_map_size",)

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.program = shaders.program("scene/mesh.vert", "scene/depth_only.frag")
        self.res = Resources()
        self.drawables = Drawables(ctx)
        self.light = LightBlock(ctx)
        self._matrix = (None, None, None)  # (scene, light basis and particle bounds, light_matrix of them)

    def _allocate(self, size):
        self.res.reset(size)
        self.depth = self.res.keep(self.ctx.depth_texture((size, size)))
        self.depth.compare_func = "<="
        self.depth.repeat_x = self.depth.repeat_y = False
        self.fbo = self.res.keep(self.ctx.framebuffer(depth_attachment=self.depth))

    def execute(self, frame: Frame):
        size = frame.settings["render.shadow_map_size"]
        if self.res.stale(size):
            self._allocate(size)
        b = frame.particles.conservative_bounds()
        key = (frame.light_basis.tobytes(), None if b is None else (b[0].tobytes(), b[1].tobytes()))
        if self._matrix[0] is not frame.scene or self._matrix[1] != key:  # made again only when they change
            self._matrix = (frame.scene, key, light_matrix(frame))
        matrix = self._matrix[2]
        self.state.target(self.fbo)
        self.fbo.clear(depth=1.0)
        write_uniform(self.program.program, "u_view_proj", matrix)
        write_uniform(self.program.program, "u_view", IDENTITY)
        self.drawables.render(self.program, content=[(frame["scene.mesh"], "3f 3x4 3x4", "in_position")])
        frame["shadow.depth"] = self.depth
        frame["shadow.matrix"] = matrix
        self.light.update(frame, matrix)
        frame["scene.light"] = self.light

    def release(self):
        self.drawables.release()
        self.light.release()
        self.res.release()


def light_matrix(frame: Frame) -> np.ndarray:
    """World -> light clip: orthographic, fitted to receivers plus where the particles can be (the
    emitters' analytic bound: no per-particle work on the CPU)."""
    lo, hi = frame.scene.receiver_bounds()
    b = frame.particles.conservative_bounds()
    if b is not None:
        lo, hi = np.minimum(lo, b[0]), np.maximum(hi, b[1])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    basis = frame.light_basis
    center = (lo + hi) / 2
    view = math3d.view_from_basis(basis, center)
    p = math3d.transform_points(corners, view)
    pad = 1e-3 + 1e-3 * float(np.abs(p).max())
    x0, y0, z0 = p.min(axis=0) - pad
    x1, y1, z1 = p.max(axis=0) + pad
    proj = math3d.orthographic(x0, x1, y0, y1, -z1, -z0)
    return (view @ proj).astype(np.float32)
