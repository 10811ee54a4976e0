"""Debug views: a frame resource drawn as an image with a colour scale, full-window or
picture-in-picture.

Every view is one ``ViewSpec`` (which resource, how its texels are laid out, which value,
which scale) rendered by the one ``DebugView`` class through shaders/ui/debug_view.frag, or
through the spec's own fragment shader (receivers.transmittance samples the particle shadow).
A spec may ask for a baseline the view computes itself (ssao.diff: the full-res AO, by the
SSAO pass's own code path into a pass instance the view owns, only while it is shown) and
for an overlay drawn by ImGui over the displayed image (sampling_grid); particles.diff's baseline
is the frame re-composited with the full-res raster particles (app/passes/particles_error.py:
FullResParticles), also only while it is shown.
A view whose resource no pass wrote this frame (psm.mode=off, SSAO disabled, a pass not in
this build) says so instead of drawing; a 1x1 resource is a pass's neutral default.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import moderngl

from app.errors import PsmlabError
from app.frame import Resources
from app.gpu.interface import GlslConstants
from app.gpu.state import NEUTRAL, Drawables
from app.gpu.uniforms import write_uniform
from app.passes.particles_error import FullResParticles
from app.ssao.params import SsaoParams
from app.ssao.passes import SsaoPass
from app.ui.sampling_grid import SamplingGrid

MAX_VIEW_SIDE = 2048

LAYOUT_WHOLE, LAYOUT_PSM_SLICE, LAYOUT_TILED = 0, 1, 2
VALUE_SCALAR, VALUE_OPTICAL_DEPTH, VALUE_VECTOR, VALUE_DIFF, VALUE_ABS_DIFF_RGB = 0, 1, 2, 3, 4
COLORMAPS = ("grey", "heat", "diverging")  # u_colormap is the index; GLSL names them COLORMAP_*
# The shaders' names for the numbers above (shaders/ui/debug_view.frag, colormap.glsl).
GLSL_CONSTANTS = GlslConstants("ui/debug_views.glsl", {
    "LAYOUT_WHOLE": LAYOUT_WHOLE, "LAYOUT_PSM_SLICE": LAYOUT_PSM_SLICE, "LAYOUT_TILED": LAYOUT_TILED,
    "VALUE_SCALAR": VALUE_SCALAR, "VALUE_OPTICAL_DEPTH": VALUE_OPTICAL_DEPTH, "VALUE_VECTOR": VALUE_VECTOR,
    "VALUE_DIFF": VALUE_DIFF, "VALUE_ABS_DIFF_RGB": VALUE_ABS_DIFF_RGB, **{f"COLORMAP_{name.upper()}": i for i, name in enumerate(COLORMAPS)},
}, doc="app/ui/debug_views.py")
DEFAULT_SHADER = "ui/debug_view.frag"
BASELINE_SSAO_FULL_RES = "ssao_full_res"
BASELINE_PARTICLES_FULL_RES = "particles_full_res"
OVERLAY_SAMPLING_GRID = "sampling_grid"
U_SOURCE, U_BASELINE, U_PARTICLE_SHADOW = 0, 1, 2


@dataclass(frozen=True)
class ViewSpec:
    name: str
    resource: str
    doc: str
    layout: int = LAYOUT_WHOLE
    value: int = VALUE_SCALAR
    channel: int = 0
    lo: float = 0.0
    hi: float = 1.0
    range_max: float = 1.0  # top of the range sliders
    range_min: float = 0.0  # bottom of the range sliders
    colormap: str = "grey"
    optical_depth_setting: bool = False  # value is -ln T when psm.format = optical_depth
    # settings under which a pass writes the resource: (key, value), (key, (allowed values...)),
    # or (key, allowed, (other key, value)): required only where the other key has that value
    requires: tuple = ()
    first_slice: str = "last"  # slice shown first: "last" (after the whole volume) or "middle"
    shader: str = DEFAULT_SHADER  # fragment shader; others read u_source, u_range, u_colormap
    particle_shadow: bool = False  # binds frame["particle_shadow"] (its GLSL as shadows/technique.glsl)
    baseline: str = ""  # BASELINE_SSAO_FULL_RES: value = resource - the view's full-res AO; BASELINE_PARTICLES_FULL_RES
    overlay: str = ""  # OVERLAY_SAMPLING_GRID: marks drawn over the displayed image

    def missing(self, settings) -> dict:
        """The required settings that ``settings`` does not have: {key: value to set} (the first
        allowed value)."""
        out = {}
        for key, allowed, *when in self.requires:
            allowed = allowed if isinstance(allowed, tuple) else (allowed,)
            if when and settings[when[0][0]] != when[0][1]:
                continue
            if settings[key] not in allowed:
                out[key] = allowed[0]
        return out


_PSM = (("psm.mode", "psm"),)
# Interleaved, 4x4 or 2x2 (app/ssao/passes.py writes the layer arrays then); on the compute path
# the depth layers exist as a texture only with layer_fetch = texture, the AO layers only unfused.
_SSAO_LAYERS = (("ssao.enabled", True), ("ssao.interleave", (4, 2)))
_COMPUTE = ("ssao.path", "compute")

VIEWS: tuple[ViewSpec, ...] = (
    ViewSpec("shadow_map", "shadow.depth", "Opaque shadow map: depth from the light (0 near, 1 far).", hi=1.0),
    ViewSpec("linear_depth", "gbuffer.linear_depth", "View-space depth of the opaque receivers (world units; 0 = sky).",
             hi=40.0, range_max=300.0, colormap="heat"),
    ViewSpec("normal", "gbuffer.normal", "World-space normals of the receivers (xyz * 0.5 + 0.5).", value=VALUE_VECTOR),
    ViewSpec("gbuffer.triangles", "gbuffer.visibility", "Visibility buffer of the compute G-buffer: which triangle "
             "of the receivers' mesh covers each pixel (its index + 1; 0 = sky), as the rasterizer decided.",
             hi=40.0, range_max=4096.0, colormap="heat", requires=(("render.gbuffer_path", "compute"),)),
    ViewSpec("ao", "ao", "The AO buffer the composite reads (1 = unoccluded).", requires=(("ssao.enabled", True),)),
    ViewSpec("psm.transmittance", "psm.texture", "PSM after propagation: transmittance from the light to the far side "
             "of the chosen slice.", layout=LAYOUT_PSM_SLICE, colormap="heat", optical_depth_setting=True, requires=_PSM),
    ViewSpec("psm.local", "psm.local", "PSM before propagation: each voxel's own (local) transmittance.",
             layout=LAYOUT_PSM_SLICE, colormap="heat", optical_depth_setting=True,
             requires=(*_PSM, ("psm.keep_local", True)), first_slice="middle"),
    ViewSpec("psm.coverage", "psm.coverage_mask", "Coverage mask: light-space cells that hold particles "
             "(propagation skips the empty rays).", colormap="heat", requires=(*_PSM, ("psm.coverage", True))),
    ViewSpec("ssao.depth_layers", "ssao.depth_layers", "Deinterleaved linear depth: one quarter-res layer per "
             "interleave offset, tiled.", layout=LAYOUT_TILED, hi=40.0, range_max=300.0, colormap="heat",
             requires=(*_SSAO_LAYERS, ("ssao.layer_fetch", "texture", _COMPUTE))),
    ViewSpec("ssao.ao_layers", "ssao.ao_layers", "Deinterleaved AO before interleaving back, tiled.",
             layout=LAYOUT_TILED, requires=(*_SSAO_LAYERS, ("ssao.fused_interleave", False, _COMPUTE))),
    # Grey depth under coloured marks: the marks stay readable on any depth.
    ViewSpec("sampling_grid", "gbuffer.linear_depth", "SSAO sample positions of one pixel (click to choose) for "
             "full-res jittered, 2x2 and 4x4 interleaved kernels, and which texels each sample index of one "
             "warp fetches, over the linear depth; modeled texture-cache hit rates beside, only with a fit "
             "of the model to a GPU's AO times that predicts (app/ssao/cache_fit.json, else the shipped H200 fit in assets/cache_fit/), labelled with that GPU.",
             hi=40.0, range_max=300.0, overlay=OVERLAY_SAMPLING_GRID),
    ViewSpec("ssao.diff", "ao", "AO of this interleave factor minus the full-res jittered AO (ssao.interleave = 1, "
             "same settings), computed while this view is shown. Blue: darker than full-res; red: lighter.",
             value=VALUE_DIFF, lo=-0.1, hi=0.1, range_min=-1.0, colormap="diverging",
             baseline=BASELINE_SSAO_FULL_RES, requires=(("ssao.enabled", True),)),
    ViewSpec("particles.diff", "hdr", "|HDR image of this particles path - the same frame with the full-res raster "
             "particles| (max over RGB; particles.resolution = full, particles.blend = raster, particles.expand = "
             "geometry, recomputed while this view is shown), amplified by the range: where the off-screen or tiled "
             "particles (or the vertex-pulled quads) are off.",
             value=VALUE_ABS_DIFF_RGB, lo=0.0, hi=0.02, range_max=1.0, colormap="heat",
             baseline=BASELINE_PARTICLES_FULL_RES),
    ViewSpec("fom.coefficients", "fom.map", "Fourier opacity map (psm.mode=fom): C_1 = sum tau cos(2 pi z), the "
             "first cosine coefficient of each ray's optical-depth density (blue < 0 < red; channels 0..3 of the "
             "first target: A, C_1, S_1, C_2).", channel=1, lo=-2.0, hi=2.0, range_min=-64.0, range_max=64.0,
             colormap="diverging", requires=(("psm.mode", "fom"),)),
    ViewSpec("moments.moments", "moments.map", "Moment map (psm.mode=moments): b_1 = sum tau z, the first power "
             "moment of depth z in [-1, 1] (blue: optical depth nearer the light; channels 0..3 of the first "
             "target: b_0..b_3).", channel=1, lo=-2.0, hi=2.0, range_min=-64.0, range_max=64.0,
             colormap="diverging", requires=(("psm.mode", "moments"),)),
    ViewSpec("receivers.transmittance", "gbuffer.position", "Particle shadow on the opaque receivers: "
             "particle_transmittance() of each receiver pixel, as the composite samples it (sky: dark blue).",
             colormap="heat", shader="ui/receiver_transmittance.frag", particle_shadow=True),
)
VIEW_NAMES = tuple(v.name for v in VIEWS)


def view_spec(name: str) -> ViewSpec:
    for v in VIEWS:
        if v.name == name:
            return v
    raise PsmlabError(f"debug view {name!r} is not allowed: expected one of {', '.join(VIEW_NAMES)}")


def _is_array(tex) -> bool:
    return isinstance(tex, moderngl.TextureArray)


def _layers(tex) -> int:
    return tex.layers if _is_array(tex) else 1


def grid_for(layers: int) -> tuple[int, int]:
    """Columns x rows for tiling ``layers`` layers (4 -> 2x2, 16 -> 4x4)."""
    cols = 1
    while cols * cols < layers:
        cols += 1
    rows = -(-layers // cols)
    return cols, rows


class DebugView:
    """Renders one ViewSpec's resource into an RGBA8 image; owns its programs, sampler and image."""

    state = NEUTRAL  # every texel of the image is written: no depth, no blend

    def __init__(self, ctx: moderngl.Context, shaders, spec: ViewSpec):
        self.ctx = ctx
        self.shaders = shaders
        self.spec = spec
        self.slice = None  # chosen on the first frame, from spec.first_slice
        self.lo, self.hi = spec.lo, spec.hi
        self.colormap = spec.colormap
        self.status = "not rendered yet"
        self.image: moderngl.Texture | None = None
        self.legend: moderngl.Texture | None = None
        self.slice_count = 1
        self.res = Resources()
        self.legend_res = Resources()
        # Samplers override the texture's own state: depth textures are read as values
        # (no compare mode) and every view reads texels unfiltered.
        self.sampler = ctx.sampler(filter=(moderngl.NEAREST, moderngl.NEAREST), compare_func="",
                                   repeat_x=False, repeat_y=False)
        self.drawables = Drawables(ctx)
        self._baseline_pass = None  # an SsaoPass (or FullResParticles) of this view's own
        self.overlay = None
        if spec.overlay == OVERLAY_SAMPLING_GRID:
            self.overlay = SamplingGrid()

    def _program(self, shader: str, array: bool, includes: dict | None = None):
        defines = {"ARRAY": int(array)} if shader == DEFAULT_SHADER else {}
        handle = self.shaders.program("common/fullscreen.vert", shader, defines=defines, includes=includes)
        return handle.program, lambda: self._draw(handle)

    def _draw(self, handle) -> None:
        self.state.apply(self.ctx)
        self.drawables.render(handle, vertices=3)

    def absent_reason(self, frame) -> str | None:
        tex = frame.resources.get(self.spec.resource) if frame is not None else None
        if tex is None:
            missing = self.spec.missing(frame.settings) if frame is not None else {}
            why = ("it needs " + ", ".join(f"{k} = {v}" for k, v in missing.items())) if missing \
                else "its pass is not in this build or did not run"
            return f"'{self.spec.resource}' is absent this frame: {why}"
        if not isinstance(tex, (moderngl.Texture, moderngl.TextureArray)):
            return f"'{self.spec.resource}' is a {type(tex).__name__}, not a texture this view can show"
        if tex.dtype[0] in "iu":
            return f"'{self.spec.resource}' holds integer texels ({tex.dtype}); this view reads normalized or float textures"
        if tex.size[:2] == (1, 1) and _layers(tex) == 1:
            return f"'{self.spec.resource}' is the 1x1 neutral default: the pass that writes it did not run"
        if self.spec.layout != LAYOUT_WHOLE and not _is_array(tex):
            return f"'{self.spec.resource}' is a 2D texture; this view expects a texture array"
        if _is_array(tex) and (self.spec.baseline or self.spec.shader != DEFAULT_SHADER):
            return f"'{self.spec.resource}' is a texture array; this view reads a 2D texture"
        if self.spec.particle_shadow:
            binding = frame.resources.get("particle_shadow")
            if binding is None or binding.technique == "off":
                from app.shadows.technique import techniques

                modes = [m for m in techniques() if m != "off"]
                return f"no particle shadow this frame: it needs psm.mode = {' or '.join(modes)}"
        return None

    def _out_size(self, tex) -> tuple[int, int]:
        w, h = tex.size[:2]
        if self.spec.layout == LAYOUT_TILED:
            cols, rows = grid_for(_layers(tex))
            w, h = w * cols, h * rows
        scale = min(1.0, MAX_VIEW_SIDE / max(w, h))
        return max(1, int(w * scale)), max(1, int(h * scale))

    def render(self, frame) -> moderngl.Texture | None:
        """Draw the view of this frame; None (and ``status`` says why) when it cannot."""
        reason = self.absent_reason(frame)
        if reason is not None:
            self.status = reason
            return None
        tex = frame[self.spec.resource]
        spec = self.spec
        array = _is_array(tex)
        layers = _layers(tex)
        if spec.layout == LAYOUT_PSM_SLICE:
            # The array may hold more than the slices (PsmLayout.layers, app/shadows/psm/layout.py, adds a
            # coverage-mask layer for psm.voxelize=raster with psm.coverage).
            self.slice_count = min(int(frame.settings["psm.depth"]), 4 * layers)
        else:
            self.slice_count = layers if spec.layout == LAYOUT_WHOLE else 1
        if self.slice is None:
            self.slice = self.slice_count - 1 if spec.first_slice == "last" else self.slice_count // 2
        self.slice = min(max(self.slice, 0), self.slice_count - 1)
        size = self._out_size(tex)
        if self.res.stale(size):
            self.res.reset(size)
            self.image = self.res.keep(self.ctx.texture(size, 4))
            self.fbo = self.res.keep(self.ctx.framebuffer([self.image]))
        optical = spec.optical_depth_setting and frame.settings["psm.format"] == "optical_depth"
        value = VALUE_OPTICAL_DEPTH if optical else spec.value
        # Restored after: a released framebuffer left bound makes moderngl's next ctx.framebuffer()
        # rebind a dead name (GL_INVALID_OPERATION). EGL contexts start with none bound: use name 0.
        bound_before = self.ctx.fbo or self.ctx.detect_framebuffer(0)
        baseline = self._baseline(frame) if spec.baseline else None
        binding = frame["particle_shadow"] if spec.particle_shadow else None
        program, draw = self._program(spec.shader, array, binding.includes if binding is not None else None)
        self.fbo.use()
        self.sampler.texture = tex
        self.sampler.use(U_SOURCE)
        if baseline is not None:
            baseline.use(U_BASELINE)
        write_uniform(program, "u_baseline", U_BASELINE)
        if binding is not None:
            binding.bind(program, U_PARTICLE_SHADOW)
        try:
            self._set_uniforms(program, value, grid_for(layers), legend=False)
            draw()
            # The legend samples nothing, but u_source is active: drawn while the sampler still
            # holds unit U_SOURCE, a depth texture there is never left to a non-shadow sampler
            # with its compare mode on (undefined in GL, tests/gl_sampling.py).
            self._render_legend()
        finally:
            self.sampler.clear(U_SOURCE)  # a bound sampler object would override the next pass's texture state
        bound_before.use()
        shape = f"{tex.size[0]}x{tex.size[1]}" + (f"x{layers} layers" if array else "")
        self.status = f"{spec.resource}: {shape}, {tex.dtype}"
        if baseline is not None and spec.baseline == BASELINE_PARTICLES_FULL_RES:
            s = frame.settings
            self.status += (f"; against the full-res raster particles (this path: particles.resolution = "
                            f"{s['particles.resolution']}, particles.blend = {s['particles.blend']}, "
                            f"particles.expand = {s['particles.expand']})")
        elif baseline is not None:
            self.status += f"; minus the full-res jittered AO (interleave {frame.settings['ssao.interleave']} vs 1)"
        if self.overlay is not None:
            self.overlay.update(frame.size, frame.settings)
        return self.image

    def _baseline(self, frame) -> moderngl.Texture:
        """The full-res jittered AO with this frame's SSAO settings: the SSAO pass's own run();
        or the frame's HDR image with the full-res raster particles."""
        if self.spec.baseline == BASELINE_PARTICLES_FULL_RES:
            if self._baseline_pass is None:
                self._baseline_pass = FullResParticles(self.ctx, self.shaders)
            return self._baseline_pass.render(frame)
        if self._baseline_pass is None:
            self._baseline_pass = SsaoPass(self.ctx, self.shaders)
        params = replace(SsaoParams.from_settings(frame.settings), interleave=1)
        return self._baseline_pass.run(frame, params, timed=False)

    def _set_uniforms(self, program, value, grid, legend: bool):
        write_uniform(program, "u_source", U_SOURCE)
        write_uniform(program, "u_layout", self.spec.layout)
        write_uniform(program, "u_slice", int(self.slice or 0))
        write_uniform(program, "u_grid", tuple(grid))
        write_uniform(program, "u_channel", self.spec.channel)
        write_uniform(program, "u_value", value)
        write_uniform(program, "u_range", (float(self.lo), float(self.hi)))
        write_uniform(program, "u_colormap", COLORMAPS.index(self.colormap))
        write_uniform(program, "u_legend", int(legend))

    def _render_legend(self):
        if self.legend_res.stale(self.colormap):
            self.legend_res.reset(self.colormap)
            self.legend = self.legend_res.keep(self.ctx.texture((256, 1), 4))
            fbo = self.legend_res.keep(self.ctx.framebuffer([self.legend]))
            program, draw = self._program(DEFAULT_SHADER, False)
            fbo.use()
            self._set_uniforms(program, VALUE_SCALAR, (1, 1), legend=True)
            draw()

    def release(self):
        self.drawables.release()
        self.sampler.release()
        if self._baseline_pass is not None:
            self._baseline_pass.release()
            self._baseline_pass = None
        self.res.release()
        self.legend_res.release()
