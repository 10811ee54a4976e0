"""A texture shown in the window: scaled to fit an area, aspect kept (shaders/ui/blit.frag)."""
from __future__ import annotations

import moderngl

from app.gpu.state import NEUTRAL, FullscreenDraw
from app.gpu.uniforms import write_uniform
from app.ui.layout import fit_viewport

U_IMAGE = 0


class Blit:
    state = NEUTRAL  # an opaque copy: no depth, no blend

    def __init__(self, ctx: moderngl.Context, shaders):
        self.ctx = ctx
        self.draw = FullscreenDraw(ctx, shaders, "ui/blit.frag")

    def fit(self, image, area, screen: moderngl.Framebuffer) -> tuple[int, int, int, int]:
        """Draw ``image`` into ``area`` (x, y, w, h) of ``screen``; returns the viewport it covers."""
        viewport = fit_viewport(image.size, area)
        screen.use()
        self.ctx.viewport = viewport
        self.state.apply(self.ctx)
        image.use(U_IMAGE)
        write_uniform(self.draw.program, "u_image", U_IMAGE)
        self.draw.render()
        self.ctx.viewport = (0, 0, *screen.size)
        return viewport

    def release(self) -> None:
        self.draw.release()
