"""No GL memory hazard in any frame psmlab renders (tests/gl_hazards.py), on llvmpipe, where a
missing glMemoryBarrier bit never shows in the image: the default frame and every path or
technique variant the settings schema offers, two frames in a row (a buffer written at the end
of frame N and read at the start of N + 1), each followed by what the window and the tools do
with a frame: every debug view that applies (ssao.diff dispatches its own SSAO, particles.diff
re-draws the particles) and the CPU readbacks (the image, the AO, the particles, the bounds, the
fitted volume, the technique's map, transmittance at points). And no barrier is called that
orders nothing in the frame."""
import numpy as np
import pytest

from app.particles.simulate import read_records
from app.renderer import Renderer
from app.shadows.sampling import sample_points
from app.ssao.reference import read_ao
from app.ui.debug_views import VIEWS, DebugView
from conftest import small_settings
from gl_hazards import HazardRecorder
from test_soak import flip_settings

TINY = {"render.size": (64, 36), "render.shadow_map_size": 512, "psm.resolution": 32, "psm.depth": 16,
        "psm.coverage_tiles": 8, "fom.resolution": 32, "moments.resolution": 32, "particles.count": 512}
# One setting away from the defaults each, plus the pairs whose paths only meet together.
VARIANTS = {
    "default": {},
    "voxelize raster": {"psm.voxelize": "raster"},
    "voxelize raster, raster clear, keep local": {"psm.voxelize": "raster", "psm.clear": "raster", "psm.keep_local": True},
    "voxelize raster, no coverage": {"psm.voxelize": "raster", "psm.coverage": False},
    # Without the compute SSAO's barrier (it has FRAMEBUFFER_BARRIER_BIT) after the propagation.
    "voxelize raster, raster clear, ssao off": {"psm.voxelize": "raster", "psm.clear": "raster", "ssao.enabled": False},
    "voxelize raster, raster clear, ssao raster": {"psm.voxelize": "raster", "psm.clear": "raster", "ssao.path": "raster"},
    "voxelize raster, ssao off": {"psm.voxelize": "raster", "ssao.enabled": False},
    "voxelize binned, ssao off": {"psm.voxelize": "binned", "ssao.enabled": False},
    "particles tiled, ssao off": {"particles.blend": "tiled", "ssao.enabled": False},
    "composite compute, ssao off": {"render.composite_path": "compute", "ssao.enabled": False},
    "gbuffer compute": {"render.gbuffer_path": "compute"},
    "particles half, upsample compute": {"particles.resolution": "half", "particles.upsample_path": "compute"},
    "particles quarter tiled, upsample and output compute": {"particles.resolution": "quarter", "particles.blend": "tiled",
                                                             "particles.upsample_path": "compute",
                                                             "render.output_path": "compute"},
    "gbuffer compute, ssao raster, particles tiled": {"render.gbuffer_path": "compute", "ssao.path": "raster",
                                                      "particles.blend": "tiled"},
    "voxelize binned": {"psm.voxelize": "binned"},
    "voxelize binned, keep local, no coverage": {"psm.voxelize": "binned", "psm.keep_local": True, "psm.coverage": False},
    "voxelize compute, keep local": {"psm.keep_local": True},
    "no coverage": {"psm.coverage": False},
    "optical depth, per-particle fetch": {"psm.format": "optical_depth", "psm.fetch": "particle"},
    "external": {"psm.mode": "external"},
    "fom": {"psm.mode": "fom"},
    "moments": {"psm.mode": "moments"},
    "moments trigonometric float16": {"psm.mode": "moments", "moments.basis": "trigonometric", "moments.count": 8,
                                       "moments.precision": "float16"},
    "fom binned": {"psm.mode": "fom", "psm.map_accumulate": "binned"},
    "moments binned trigonometric float16": {"psm.mode": "moments", "psm.map_accumulate": "binned",
                                              "moments.basis": "trigonometric", "moments.count": 8,
                                              "moments.precision": "float16"},
    "many particles, fom binned": {"particles.count": 10000, "psm.mode": "fom", "psm.map_accumulate": "binned"},
    "psm off": {"psm.mode": "off"},
    "ssao raster 4x4": {"ssao.path": "raster"},
    "ssao raster 2x2": {"ssao.path": "raster", "ssao.interleave": 2},
    "ssao raster full-res, blur": {"ssao.path": "raster", "ssao.interleave": 1, "ssao.blur": True},
    "ssao full-res": {"ssao.interleave": 1},
    "ssao 2x2": {"ssao.interleave": 2},
    "ssao layer buffer": {"ssao.layer_fetch": "buffer"},
    "ssao fused": {"ssao.fused_interleave": True},
    "ssao fused, layer buffer, 2x2": {"ssao.fused_interleave": True, "ssao.layer_fetch": "buffer", "ssao.interleave": 2},
    "ssao octahedral normals": {"ssao.normal_fetch": "layers_oct"},
    "ssao full-res normals": {"ssao.normal_fetch": "full"},
    "ssao blur": {"ssao.blur": True},
    "ssao off": {"ssao.enabled": False},
    "particles tiled": {"particles.blend": "tiled"},
    "particles half": {"particles.resolution": "half"},
    "particles quarter, no refine": {"particles.resolution": "quarter", "particles.edge_refine": False},
    "particles half tiled": {"particles.resolution": "half", "particles.blend": "tiled"},
    "particles vertex pulling": {"particles.expand": "vertex"},
    "per-vertex fetch": {"psm.fetch": "vertex"},
    "particles half, per-vertex fetch 2x2, vertex pulling": {"particles.resolution": "half", "psm.fetch": "vertex",
                                                             "psm.fetch_grid": 2, "particles.expand": "vertex"},
    "particles half, vertex pulling": {"particles.resolution": "half", "particles.expand": "vertex"},
    "particles unlit": {"particles.lit": False},
    "no particles": {"particles.count": 0},
    # Past one sort tile (2048 keys) and one bin's worth: the multi-group paths of the sort, bins and tiles.
    "many particles": {"particles.count": 10000},
    "many particles, binned, tiled": {"particles.count": 10000, "psm.voxelize": "binned", "particles.blend": "tiled"},
    "composite and output compute": {"render.composite_path": "compute", "render.output_path": "compute"},
    "output compute": {"render.output_path": "compute"},
}


def _readbacks(renderer, frame):
    """What captures, tests and the tools read of a frame on the CPU."""
    renderer.read_color()
    read_ao(frame)
    if frame.particles.count:
        read_records(frame["particles.buffer"], frame.particles.count)
    if "particles.bounds" in frame.resources:
        frame["particles.bounds"].read()
    if "psm.volume" in frame.resources:
        frame["psm.volume"].resolve()
    for name in ("psm.texture", "psm.local", "fom.map", "moments.map", "ssao.depth_layers", "ssao.ao_layers"):
        if name in frame.resources:
            frame[name].read()
    if frame["particle_shadow"].technique != "off":
        sample_points(renderer, np.array([[0.0, 1.0, 0.0], [0.5, 0.5, 0.5]]))


def _views(ctx, renderer, frame, rec, views):
    for spec in VIEWS:
        view = views.get(spec.name)
        if view is None:
            view = views[spec.name] = DebugView(ctx, renderer.shaders, spec)
        with rec.label(f"debug view {spec.name}"):
            view.render(frame)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_two_frames_have_no_memory_hazard(ctx, default_scene, variant):
    settings = small_settings(default_scene, **{**TINY, **VARIANTS[variant]})
    views = {}
    with HazardRecorder(ctx) as rec:
        renderer = Renderer(ctx, default_scene, settings, debug=True)
        try:
            rec.watch(renderer)
            for _ in range(2):
                frame = renderer.render()
                rec.name_resources(frame.resources)
                _views(ctx, renderer, frame, rec, views)
                with rec.label("readbacks"):
                    _readbacks(renderer, frame)
                rec.next_frame()
        finally:
            for view in views.values():
                view.release()
            renderer.release()
    assert rec.commands > 0
    assert not rec.hazards and not rec.mismatches, rec.report()
    # Every glMemoryBarrier the frame calls orders something in it: on an NVIDIA GPU each one
    # drains the pipeline between dispatches, so one that orders nothing costs time for nothing.
    idle = sorted(set(rec.barrier_sites) - rec.used_sites)
    assert not idle, f"barriers that order no later access in this variant: {idle}"


# What an artist does in the window: one renderer, a setting switched between frames, so a
# frame's first reader meets the last frame's writer of another path.
SWITCHES = ("voxelize raster", "voxelize binned", "voxelize raster, raster clear, ssao off", "particles tiled",
            "particles half tiled", "composite and output compute", "ssao raster 4x4", "ssao fused", "fom",
            "moments", "fom binned", "fom", "default", "particles vertex pulling", "voxelize binned, ssao off", "psm off", "default")


def _recorded_frames(ctx, scene, steps) -> HazardRecorder:
    """One renderer, a frame after each step; ``steps``: (label, change(renderer)) pairs."""
    with HazardRecorder(ctx) as rec:
        renderer = Renderer(ctx, scene, small_settings(scene, **TINY), debug=True)
        try:
            rec.watch(renderer)
            for label, change in steps:
                change(renderer)
                with rec.label(label):
                    frame = renderer.render()
                rec.name_resources(frame.resources)
                with rec.label("readbacks"):
                    _readbacks(renderer, frame)
                rec.next_frame()
        finally:
            renderer.release()
    return rec


def _switch(scene, variant):
    return lambda renderer: renderer.settings.update(small_settings(scene, **{**TINY, **VARIANTS[variant]}).as_dict())


def test_settings_switched_between_frames_leave_no_memory_hazard(ctx, default_scene):
    rec = _recorded_frames(ctx, default_scene, [(f"switched to {v}", _switch(default_scene, v)) for v in SWITCHES])
    ran = " ".join(str(entry[2]) for entry in rec.log)
    for program in ("binned.comp", "particles_tiled_blend.comp", "composite.comp", "propagate.comp", "depth_map"):
        assert program in ran, program  # each switch took effect
    assert not rec.hazards and not rec.mismatches, rec.report()


@pytest.mark.parametrize("seed", [1, 2])
def test_a_random_walk_through_the_settings_leaves_no_hazard(ctx, default_scene, seed):
    """Combinations no variant above names: three settings of the whole schema changed at random
    (test_soak.py's values) before each of 25 frames, every frame recorded."""
    rng = np.random.default_rng(seed)
    rec = _recorded_frames(ctx, default_scene,
                           [(f"random frame {n}", lambda renderer: flip_settings(renderer, rng, 3)) for n in range(25)])
    assert rec.commands > 25
    assert not rec.hazards and not rec.mismatches, rec.report()
