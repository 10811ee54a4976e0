"""Every compute dispatch at the schema's maxima (app/settings.py) within the work-group counts
GL guarantees (app/gpu/limits.py GL_MINIMUM: 65535 per dimension, what llvmpipe has), and every
compute program the app builds within the image and block counts GL guarantees where they are
tighter than llvmpipe's (8 image uniforms on units 0..7, llvmpipe: 32 on 192 units). llvmpipe
runs what it is given, so neither shows in a rendering test.

The group counts are computed by the planning functions the passes dispatch with; the expected
bound is the GL table, not the code."""
import ctypes

import pytest

from app.gpu.limits import GL_MINIMUM, MAX_GROUPS, cover
from app.particles.bounds import bounds_groups
from app.particles.simulate import dispatch_groups
from app.particles.sort import _entries, key_groups, key_tiles, scan_groups
from app.passes.particles_tiled import TILED_BIN_GROUP, plan_tiles
from app.settings import SCHEMA_BY_KEY
from app.shadows.psm.binned import plan_bins
from app.shadows.psm.constants import BIN_STAGE
from app.shadows.psm.layout import PsmLayout
from app.ssao.kernel import layer_size
from app.ssao.params import parse_group_shape

import app.gpu.limits as limits
from frame_bytes import frame_bytes
from gl_sampling import SHADOW
from gl_state import SAMPLER_TARGETS
from test_frame_hazards import VARIANTS

SAMPLER_TYPES = set(SAMPLER_TARGETS) | SHADOW


def _max_size():
    s = SCHEMA_BY_KEY["render.size"]
    return (int(s.hi), int(s.hi))


def _choices(key):
    return SCHEMA_BY_KEY[key].choices


def dispatches_at_maxima():
    """(name, (x, y, z)) of every compute dispatch at the schema's largest settings."""
    n, size = int(SCHEMA_BY_KEY["particles.count"].hi), _max_size()
    out = [("simulate", (*dispatch_groups(n), 1)), ("bounds", (bounds_groups(n), 1, 1)),
           ("sort keys", (key_groups(n), 1, 1)), ("sort histogram/scatter", (key_tiles(n), 1, 1)),
           ("sort scan", (*scan_groups(_entries(n)[0]), 1))]
    tiled = plan_tiles(size, n)
    out += [("tiled bin clear", (*limits.grid(-(-tiled.bins // TILED_BIN_GROUP)), 1)),
            ("tiled bin count/scatter", (*limits.grid(-(-n // TILED_BIN_GROUP)), 1)),
            ("tiled scan", (*scan_groups(tiled.bins), 1)), ("tiled blend", (*tiled.tiles, 1))]
    for voxelize in ("raster", "compute", "binned"):
        layout = PsmLayout(max(_choices("psm.resolution")), max(_choices("psm.depth")), "optical_depth", True, True,
                           voxelize, max(_choices("psm.coverage_tiles")))
        out += [(f"psm clear ({voxelize})", (*layout.ray_groups, layout.layers)),
                (f"psm propagate ({voxelize})", (*layout.ray_groups, 1))]
    out.append(("psm voxelize (compute)", (*limits.grid(n), 1)))
    bins = plan_bins(PsmLayout(1024, 512, "rgba8", True, False, "binned", 64), n)
    out += [("psm bin", (*limits.grid(-(-n // BIN_STAGE)), 1)), ("psm binned", (bins.tiles, bins.tiles, 1))]
    for interleave in _choices("ssao.interleave"):
        grid = layer_size(size, interleave)
        for shape in _choices("ssao.group_shape"):
            group = parse_group_shape(shape) if shape != "auto" else (8, 8)
            out.append((f"ssao ao {interleave}x{interleave} {shape}", (*cover(grid, group), interleave ** 2)))
        out.append((f"ssao (de)interleave {interleave}x{interleave}", (*cover(grid, (8, 8)), 1)))
    for shape in _choices("render.screen_group_shape"):
        out.append((f"screen {shape}", (*cover(size, parse_group_shape(shape)), 1)))
    return out


def _over(dispatches, limit):
    return [(name, groups) for name, groups in dispatches if any(g > m for g, m in zip(groups, limit))
            or any(g < 1 for g in groups)]


def test_every_dispatch_at_the_schema_maxima_fits_the_work_group_counts_gl_guarantees():
    found = dispatches_at_maxima()
    assert len(found) > 30
    assert _over(found, GL_MINIMUM["GL_MAX_COMPUTE_WORK_GROUP_COUNT"]) == []


def test_the_check_sees_a_one_row_dispatch_over_65535_groups():
    """The tiled blend's scan before app/gpu/limits.grid: one row of 501K groups."""
    tiles = -(-plan_tiles(_max_size(), int(SCHEMA_BY_KEY["particles.count"].hi)).bins // 1024)
    assert tiles > MAX_GROUPS
    assert _over([("one row", (tiles, 1, 1))], GL_MINIMUM["GL_MAX_COMPUTE_WORK_GROUP_COUNT"]) == [("one row", (tiles, 1, 1))]


def test_this_context_allows_what_gl_guarantees(ctx):
    """llvmpipe reports GL's minimum counts exactly; a driver reporting less is not GL 4.5."""
    counts = ctx.info["GL_MAX_COMPUTE_WORK_GROUP_COUNT"]
    assert all(c >= m for c, m in zip(counts, GL_MINIMUM["GL_MAX_COMPUTE_WORK_GROUP_COUNT"]))
    assert _over(dispatches_at_maxima(), counts) == []


# Settings that together build every compute program variant of a frame with the most resources
# bound: each PSM voxelization with coverage and the local copy, the tiled blend (full and
# off-screen) under every particle-shadow technique, the compute SSAO paths, compute screen passes and G-buffer.
_PATHS = [
    {"psm.voxelize": "compute", "psm.keep_local": True, "particles.blend": "tiled", "ssao.interleave": 4, "ssao.path": "compute",
     "ssao.layer_fetch": "buffer", "ssao.normal_fetch": "layers_oct", "ssao.blur": True,
     "render.composite_path": "compute", "render.output_path": "compute", "render.gbuffer_path": "compute"},
    {"psm.voxelize": "binned", "psm.keep_local": True, "psm.format": "optical_depth", "ssao.interleave": 2, "ssao.path": "compute",
     "ssao.fused_interleave": True, "particles.blend": "tiled", "particles.resolution": "half",
     "particles.upsample_path": "compute"},
    {"psm.voxelize": "raster", "psm.clear": "compute", "psm.keep_local": True, "ssao.interleave": 1, "ssao.path": "compute",
     "particles.blend": "tiled", "psm.fetch": "particle"},
    *({"psm.mode": mode, "particles.blend": "tiled"} for mode in ("moments", "fom", "external", "off")),
]
_IMAGE_TYPES = range(0x904C, 0x906D)  # GL_IMAGE_1D .. GL_UNSIGNED_INT_IMAGE_2D_MULTISAMPLE_ARRAY
_GET_UNIFORM = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_int))


def image_units(ctx, program) -> list:
    """The image unit of each active image uniform (glGetUniformiv: moderngl's Uniform.value
    reads an image uniform's unit back wrong once other programs have run)."""
    get = _GET_UNIFORM(ctx.mglo._context.load_opengl_function("glGetUniformiv"))
    units = []
    for name in program:
        m = program[name]
        if getattr(m, "gl_type", None) in _IMAGE_TYPES:
            value = ctypes.c_int(-1)
            get(program.glo, m.location, ctypes.byref(value))
            units.append(value.value)
    return units


def _compute_programs(make_renderer, scene):
    from conftest import small_settings

    programs = {}
    for path in _PATHS:
        r = make_renderer(scene, small_settings(scene, **path))
        r.render()
        for key, handle in r.shaders.handles.items():
            if key[0] == "compute":
                programs[(key[1], key[2], key[3])] = handle.program
    return programs


def test_every_compute_program_fits_the_image_and_block_counts_gl_guarantees(ctx, make_renderer, default_scene):
    programs = _compute_programs(make_renderer, default_scene)
    assert {"shadows/psm/propagate.comp", "shadows/psm/binned.comp", "scene/particles_tiled_blend.comp",
            "ssao/deinterleave.glsl", "particles/sort_digits.comp"} <= {key[0] for key in programs}
    over = []
    for key, program in programs.items():
        members = [program[name] for name in program]
        units = image_units(ctx, program)
        blocks = [m for m in members if type(m).__name__ == "UniformBlock"]
        storage = [m for m in members if type(m).__name__ == "StorageBlock"]
        if (len(units) > GL_MINIMUM["GL_MAX_COMPUTE_IMAGE_UNIFORMS"] or any(u >= GL_MINIMUM["GL_MAX_IMAGE_UNITS"] for u in units)
                or len(blocks) > GL_MINIMUM["GL_MAX_COMPUTE_UNIFORM_BLOCKS"]
                or len(storage) > GL_MINIMUM["GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS"]):
            over.append((key[0], dict(key[1]), sorted(units), len(blocks), len(storage)))
    assert over == []


@pytest.mark.parametrize("images", [9])
def test_the_image_check_sees_a_ninth_image(ctx, images):
    """A compute shader with 9 image uniforms links on llvmpipe (32 allowed), over the 8 GL guarantees."""
    decls = "\n".join(f"layout(r32f, binding = {i}) uniform image2D u_{i};" for i in range(images))
    body = " + ".join(f"imageLoad(u_{i}, ivec2(0)).r" for i in range(images))
    program = ctx.compute_shader(f"#version 450\nlayout(local_size_x = 1) in;\n{decls}\n"
                                 f"void main() {{ imageStore(u_0, ivec2(0), vec4({body})); }}")
    try:
        units = image_units(ctx, program)
        assert len(units) == images > GL_MINIMUM["GL_MAX_COMPUTE_IMAGE_UNIFORMS"]
        assert max(units) >= GL_MINIMUM["GL_MAX_IMAGE_UNITS"]
    finally:
        program.release()


def test_the_running_driver_meets_every_minimum_of_the_table(ctx):
    """A conforming driver reports at least the table's minimum everywhere: a value above what
    llvmpipe has would be a wrong entry, not a tight one."""
    have = limits.driver_limits(ctx)
    assert set(have) == set(GL_MINIMUM)
    for key, minimum in GL_MINIMUM.items():
        pairs = zip(have[key], minimum) if isinstance(minimum, tuple) else [(have[key], minimum)]
        assert all(h >= m for h, m in pairs), (key, have[key], minimum)
    assert ctx.error == "GL_NO_ERROR"



def _samplers(program) -> int:
    return sum(1 for name in program if getattr(program[name], "gl_type", None) in SAMPLER_TYPES)


def test_every_program_samples_at_most_the_texture_units_gl_guarantees(ctx, default_scene):
    """llvmpipe lets a stage sample 32 texture units; GL 4.5 guarantees 16 per stage. Counted per
    program (a sampler of two stages counts once: the stricter reading), for every program of
    every frame variant of test_frame_hazards.py with its debug views."""
    seen = {}
    for variant in VARIANTS:
        frame_bytes(ctx, default_scene, variant, inspect=lambda library: seen.update(
            {key: _samplers(h.program) for key, h in library.handles.items()}))
    assert len(seen) > 50 and max(seen.values()) >= 4  # the count sees samplers
    limit = min(GL_MINIMUM[k] for k in ("GL_MAX_TEXTURE_IMAGE_UNITS", "GL_MAX_COMPUTE_TEXTURE_IMAGE_UNITS"))
    assert {key[1]: n for key, n in seen.items() if n > limit} == {}
