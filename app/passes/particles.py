"""Particles: soft discs facing the viewer, sorted back to front, alpha-blended over the HDR
scene and lit by the sun through the particle shadow (self-shadowing).

Timed steps: particles.sort, the GPU radix sort of view depth (app/particles/sort.py) into
the uint32 element buffer the draw uses, over the depth range of frame['particles.bounds'];
and particles.draw. No per-particle data passes through the CPU.

particles.resolution = half / quarter draws the same sorted particles with the same shaders
off screen (app/passes/particles_offscreen.py, Cantlay, GPU Gems 3 ch. 23): steps
particles.downsample_depth, particles.draw (into the low-res target), particles.upsample and,
with particles.edge_refine, particles.edge_refine (the edge pixels re-drawn at full resolution).

particles.blend = tiled replaces the draw (full-res, or the off-screen one) by the compute tiled
blend of app/passes/particles_tiled.py: steps particles.bin and particles.blend (the edge
re-draw stays a raster draw). Its bins' GPU memory is frame.stats["particles.tiled_bytes"].

particles.expand says how every raster draw (full-res, off-screen, edge re-draw) makes the quads:
geometry (the reference) draws one point per particle from the sorted element buffer and
shaders/scene/particle.geom expands it; vertex draws 6 vertices per particle as triangles from an
empty vertex array, and shaders/scene/particle.vert (PARTICLES_VERTEX_PULL) reads slot v / 6's
particle through the sort's indices and the records, bound as storage buffers
(app/particles/bindings.py: PARTICLES_RECORDS, PARTICLES_DRAW_ORDER). Same triangles, same
fragment shader: the same image up to the rasterizer's rounding; no uniform or buffer is written for
it, two buffers are bound.

psm.fetch says where the particle shadow is fetched (``fetch_defines``): per pixel (the
reference), once per particle, or (vertex) at the vertices of the quad tessellated into
psm.fetch_grid^2 cells, interpolated across them: the geometry shader then emits a strip per row
of cells, the vertex-pulled draw 6 vertices per cell. The tiled blend draws no quads: it fetches
per pixel under vertex (as it ignores particles.expand).
"""
from __future__ import annotations

import numpy as np

from app.errors import GpuError
from app.frame import Frame, Pass
from app.gpu.glext import get_integer
from app.gpu.state import ALPHA_BLEND, Drawables, PipelineState
from app.gpu.uniforms import write_uniform
from app.particles.bindings import CONSTANTS as BINDINGS
from app.particles.sort import GpuSort
from app.passes.particles_offscreen import (LOWRES_DRAW_STATE, RESOLUTION_FACTORS, OffscreenParticles, lowres_size,
                                            lowres_view_proj)
from app.passes.particles_tiled import TiledBlend, bind_shading

GL_MAX_VERTEX_SHADER_STORAGE_BLOCKS = 0x90D6
GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS = 0x90DD
PULLED_BLOCKS = 2  # particles.expand = vertex: the indices and the records, read by the vertex shader
CORNERS = 6        # vertices per particle of the vertex-pulled draw: two triangles of its quad


def fetch_defines(settings, quads: bool = True) -> dict:
    """The defines of psm.fetch for scene/particle_shade.glsl and its users (the raster draw, the
    tiled blend): where the particle shadow is fetched, and psm.fetch=vertex's grid. Without
    ``quads`` (the tiled blend, which draws none to interpolate across) vertex fetches per pixel."""
    fetch = settings["psm.fetch"]
    if fetch == "vertex" and not quads:
        fetch = "pixel"
    return {"PSM_FETCH_PER_PARTICLE": int(fetch == "particle"), "PSM_FETCH_PER_VERTEX": int(fetch == "vertex"),
            "PARTICLE_FETCH_GRID": int(settings["psm.fetch_grid"]) if fetch == "vertex" else 1}


class ParticlesPass(Pass):
    name = "particles"
    reads = ("particles.buffer", "particles.bounds", "hdr", "hdr.fbo", "shadow.depth", "scene.light", "particle_shadow",
             "gbuffer.depth", "gbuffer.linear_depth")
    writes = ("hdr",)
    # Depth-tested against the opaque depth, not written: particles are blended back to front.
    # The off-screen steps apply their own states (app/passes/particles_offscreen.py).
    state = PipelineState(depth_test=True, depth_write=False, blend=ALPHA_BLEND)
    times_own_steps = True
    sized_by = ("render.size", "particles.count")

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.drawables = Drawables(ctx)
        self.sorter = GpuSort(ctx, shaders)
        self.offscreen = OffscreenParticles(ctx, shaders)
        self.tiled = TiledBlend(ctx, shaders)
        self._checked_pull = False

    def needed(self, frame: Frame) -> bool:
        return frame.particles.count > 0

    def execute(self, frame: Frame):
        n = frame.particles.count
        view = frame.camera.view
        with frame.step("particles.sort"):
            self.sorter.sort(frame["particles.buffer"], n, frame["particles.bounds"],
                             np.asarray(view, np.float32)[:3, 2])
        frame.stats["particles.sort_bytes"] = self.sorter.memory_bytes()
        factor = RESOLUTION_FACTORS[frame.settings["particles.resolution"]]
        tiled = frame.settings["particles.blend"] == "tiled"
        if not tiled:
            self.tiled.release_buffers()
        if factor == 1:
            self.offscreen.release_targets()
            if tiled:
                self._tiled(frame, n, frame.size, frame.camera.view_proj, frame["gbuffer.depth"], frame["hdr"], False)
                return
            with frame.step("particles.draw"):
                self._draw(frame, n, self.state, frame["hdr.fbo"], frame.camera.view_proj)
            return
        off = self.offscreen
        off.targets(frame.size, factor)
        frame.stats["particles.offscreen_bytes"] = off.memory_bytes()
        with frame.step("particles.downsample_depth"):
            off.downsample(frame)
        view_proj = lowres_view_proj(frame.camera.view_proj, frame.size, factor)
        if tiled:
            self._tiled(frame, n, lowres_size(frame.size, factor), view_proj, off.depth, off.particles, True)
        else:
            with frame.step("particles.draw"):
                self._draw(frame, n, LOWRES_DRAW_STATE, off.draw_fbo, view_proj)
        refine = bool(frame.settings["particles.edge_refine"])
        with frame.step("particles.upsample"):
            off.upsample(frame, refine)
        if refine:
            with frame.step("particles.edge_refine"):
                self._draw(frame, n, self.state, frame["hdr.fbo"], frame.camera.view_proj, edge_factor=factor)

    def _tiled(self, frame: Frame, n: int, size, view_proj, depth, target, transmittance: bool):
        """The compute tiled blend of the sorted particles into ``target`` (size ``size``),
        tested against ``depth``; ``transmittance``: the off-screen (colour, transmittance) target."""
        tiled = self.tiled
        tiled.write_params(frame, n, size, view_proj)
        frame.stats["particles.tiled_bytes"] = tiled.memory_bytes()
        with frame.step("particles.bin"):
            tiled.bin(frame, self.sorter.index, n)
        with frame.step("particles.blend"):
            tiled.blend(frame, self.sorter.index, depth, target,
                        {**fetch_defines(frame.settings, quads=False), "TILED_TRANSMITTANCE": int(transmittance)})

    def _draw(self, frame: Frame, n: int, state: PipelineState, fbo, view_proj, edge_factor: int = 0):
        """The sorted particles into ``fbo``; with ``edge_factor`` only into the full-res pixels
        next to a depth-edge tile of the off-screen target of that factor."""
        ctx = self.ctx
        view = frame.camera.view
        shadow = frame["particle_shadow"]
        pull = frame.settings["particles.expand"] == "vertex"
        fetch = fetch_defines(frame.settings)
        grid = fetch["PARTICLE_FETCH_GRID"]
        handle = self.shaders.program("scene/particle.vert", "scene/particle.frag", None if pull else "scene/particle.geom",
                                      defines={**fetch, "PARTICLES_EDGE_ONLY": int(edge_factor > 0),
                                               "PARTICLES_VERTEX_PULL": int(pull)},
                                      includes=shadow.includes)
        p = handle.program
        state.apply(ctx)
        state.target(fbo)
        unit = bind_shading(frame, p)
        if edge_factor:
            self.offscreen.minmax.use(unit)
            write_uniform(p, "u_lowres_minmax", unit)
            write_uniform(p, "u_factor", edge_factor)
        # Rows of the view's rotation part are the camera axes (row-vector layout: columns).
        write_uniform(p, "u_cam_right", tuple(float(x) for x in view[:3, 0]))
        write_uniform(p, "u_cam_up", tuple(float(x) for x in view[:3, 1]))
        write_uniform(p, "u_view_proj", view_proj)
        write_uniform(p, "u_lit", int(frame.settings["particles.lit"]))
        if pull:
            self._check_pull()
            frame["particles.buffer"].bind_to_storage_buffer(BINDINGS["PARTICLES_RECORDS"])
            self.sorter.index.bind_to_storage_buffer(BINDINGS["PARTICLES_DRAW_ORDER"])
            # No vertex attributes: each vertex finds its particle from gl_VertexID.
            self.drawables.render(handle, ctx.TRIANGLES, vertices=CORNERS * grid * grid * n)
            return
        self.drawables.render(handle, ctx.POINTS, vertices=n,
                              content=[(frame["particles.buffer"], "4f 4f", "in_position_radius", "in_color_alpha")],
                              index_buffer=self.sorter.index)

    def _check_pull(self) -> None:
        """Refuse particles.expand = vertex where vertex shaders see too few storage blocks (GL
        4.5's minimum there is 0) or the binding points stop short of PARTICLES_DRAW_ORDER (its
        minimum is 8): the draw would fail with a driver message instead."""
        if self._checked_pull:
            return
        blocks = get_integer(self.ctx, GL_MAX_VERTEX_SHADER_STORAGE_BLOCKS)
        points = get_integer(self.ctx, GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS)
        if blocks < PULLED_BLOCKS or points <= BINDINGS["PARTICLES_DRAW_ORDER"]:
            raise GpuError(f"particles.expand=vertex reads {PULLED_BLOCKS} storage buffers in the vertex shader, the "
                           f"last at binding {BINDINGS['PARTICLES_DRAW_ORDER']}; this GPU allows {blocks} "
                           f"(GL_MAX_VERTEX_SHADER_STORAGE_BLOCKS) at {points} binding points "
                           f"(GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS): use particles.expand=geometry")
        self._checked_pull = True

    def release(self):
        self.drawables.release()
        self.sorter.release()
        self.offscreen.release()
        self.tiled.release()
