"""The pipeline (app/renderer.py): declared reads and writes are checked, declared state is
applied, and the text the architecture page shows is the pipeline's own."""
import ctypes
from pathlib import Path

import pytest

from app.errors import GpuError
from app.frame import Pass, Resources
from app.gpu.state import ADDITIVE_BLEND, PipelineState
from app.passes.composite import CompositePass
from app.passes.geometry import GeometryPass
from app.passes.output import OutputPass
from app.renderer import PipelineError, Renderer, check_resource_flow, default_pipeline, describe_pipeline
from conftest import small_settings

ARCHITECTURE = Path(__file__).resolve().parent.parent / "docs" / "architecture.md"


def test_the_default_pipeline_connects():
    check_resource_flow(default_pipeline())
    for cls in default_pipeline():
        assert isinstance(cls.state, PipelineState), cls.name


def test_a_read_before_its_writer_names_both():
    with pytest.raises(PipelineError, match="pass 'composite' reads 'gbuffer.depth', but only the later pass "
                                            "'geometry' writes it"):
        check_resource_flow([CompositePass, GeometryPass])


def test_a_read_nothing_writes_is_refused_when_the_renderer_is_built(ctx, default_scene):
    with pytest.raises(PipelineError, match="pass 'output' reads 'hdr', but no pass writes it"):
        Renderer(ctx, default_scene, small_settings(default_scene), pipeline=[GeometryPass, OutputPass])


class _Sneaky(Pass):
    name = "sneaky"
    writes = ("declared",)

    def execute(self, frame):
        frame["declared"] = 1
        frame["undeclared"] = 2


def test_an_undeclared_write_fails_in_debug_mode(ctx, default_scene):
    r = Renderer(ctx, default_scene, small_settings(default_scene), pipeline=[_Sneaky], debug=True)
    try:
        with pytest.raises(PipelineError, match="pass 'sneaky' wrote undeclared"):
            r.render()
    finally:
        r.release()


class _Probe(Pass):
    """Records the GL state it runs under."""

    name = "probe"
    state = PipelineState(depth_test=True, cull=True, blend=ADDITIVE_BLEND)
    seen = None

    def execute(self, frame):
        _Probe.seen = gl_enabled(frame.ctx)


GL_CAPS = {"DEPTH_TEST": 0x0B71, "CULL_FACE": 0x0B44, "BLEND": 0x0BE2}


def gl_enabled(ctx) -> dict:
    """glIsEnabled of each capability, asked of the driver (not of moderngl's bookkeeping)."""
    fn = ctypes.CFUNCTYPE(ctypes.c_ubyte, ctypes.c_uint)(ctx.mglo._context.load_opengl_function("glIsEnabled"))
    return {name: bool(fn(cap)) for name, cap in GL_CAPS.items()}


class _After(Pass):
    name = "after"  # declares nothing: runs under the neutral state

    def execute(self, frame):
        _After.seen = gl_enabled(frame.ctx)


def test_each_pass_runs_under_its_declared_state(ctx, default_scene):
    r = Renderer(ctx, default_scene, small_settings(default_scene), pipeline=[_Probe, _After])
    try:
        r.render()
    finally:
        r.release()
    assert _Probe.seen == {"DEPTH_TEST": True, "CULL_FACE": True, "BLEND": True}
    assert _After.seen == {"DEPTH_TEST": False, "CULL_FACE": False, "BLEND": False}


def test_the_architecture_page_shows_the_pipeline_as_it_is():
    assert describe_pipeline(default_pipeline()) in ARCHITECTURE.read_text(encoding="utf-8")


def test_the_light_basis_turns_with_the_light_from_frame_to_frame(make_renderer, default_scene):
    """Frames of one renderer share math3d.LightBasis: a light moved by 0.006 degrees across
    light_basis's up-vector switch turns the PSM volume and the shadow map by as little, where
    each direction's own basis turns by 90 degrees. A new scene starts again from its own."""
    import numpy as np

    from app import math3d

    before, after = np.array([0.0447, -0.999, 0.0]), np.array([0.0448, -0.999, 0.0])
    r = make_renderer(default_scene, small_settings(default_scene, **{"light.direction": tuple(before)}))
    first = r.render()
    assert np.array_equal(first.light_basis, math3d.light_basis(first.light_dir))
    volume, shadow = first["psm.volume"].basis.copy(), np.array(first["shadow.matrix"], np.float64)
    r.settings["light.direction"] = tuple(after)
    second = r.render()
    own = math3d.light_basis(second.light_dir)
    assert np.allclose(second["psm.volume"].basis, second.light_basis)
    assert np.abs(second["psm.volume"].basis - volume).max() < 1e-3 < np.abs(own - volume).max()
    # The shadow map's light view turns as little (its orthographic fit may move a little too).
    assert np.abs(np.array(second["shadow.matrix"], np.float64) - shadow).max() < 1e-2 * np.abs(shadow).max()
    r.set_scene(default_scene)
    assert np.array_equal(r.render().light_basis, own)


class _Greedy(Pass):
    """Makes one GL object sized by render.size's width: past 100 px, more than llvmpipe holds
    (its textures stop at 1 GiB; this one is 2 GiB); optionally a framebuffer of it."""

    name = "greedy"
    framed = False
    runs = 0

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.res = Resources()

    def execute(self, frame):
        _Greedy.runs += 1
        w = frame.size[0]
        if self.res.stale(w):
            self.res.reset(w)
            if self.framed:  # 16384^2 RGBA32F: 4 GiB, so the attachment is missing and moderngl raises
                tex = self.res.keep(self.ctx.texture((16384, 16384) if w > 100 else (4, 4), 4, dtype="f4"))
                self.res.keep(self.ctx.framebuffer([tex]))
            else:
                self.res.keep(self.ctx.texture_array((1024, 1024, 512) if w > 100 else (4, 4, 4), 1, dtype="u4"))

    def release(self):
        self.res.release()


@pytest.mark.parametrize("framed", (False, True))
def test_a_pass_the_gpu_cannot_hold_is_refused_by_name_until_its_settings_change(ctx, default_scene, framed):
    class Greedy(_Greedy):
        pass

    Greedy.framed = framed
    s = small_settings(default_scene, **{"render.size": (128, 96)})
    r = Renderer(ctx, default_scene, s, pipeline=[Greedy])
    try:
        why = "framebuffer is not complete" if framed else "GL_OUT_OF_MEMORY"
        with pytest.raises(GpuError, match=rf"^render.size=128x96: pass 'greedy' could not make its GPU objects \(.*{why}.*lower render.size$"):
            r.render()
        runs = Greedy.runs
        # The same settings again: refused as before, without drawing into what was made.
        with pytest.raises(GpuError, match="pass 'greedy'"):
            r.render(time=1.0)
        assert Greedy.runs == runs
        r.settings = small_settings(default_scene, **{"render.size": (64, 48)})
        r.render()
        assert Greedy.runs == runs + 1
        assert ctx.error == "GL_NO_ERROR"
    finally:
        r.release()
