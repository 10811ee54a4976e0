"""The bench's sweeps: which configurations each suite measures, their labels, the scenes they
run on, and the settings each gets (through ``app.settings.layered_settings``, the one layering:
the scene's, then the sweep's, then the user's --preset / --set / --time / --size).

A ``--set KEY=VALUE`` is applied last, over the sweep (sweeping over that key then collapses;
identical configurations are measured once).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app import DEFAULT_SCENE, SCENE_DIR
from app.bench.talk import talk_figures
from app.commands.common import user_layer
from app.scene import load_scene
from app.profile import AUTO, PATH_KEY_BY_NAME, at_reference, resolve
from app.settings import SCHEMA_BY_KEY, layered_settings
from app.shadows.moments.reconstruction import variant_label

TALK = talk_figures()

SUITES = ("psm", "ssao", "particles", "screen", "frame", "cpu")
SPARSE_SCENE = SCENE_DIR / "sparse.toml"
# Scenes made to break the 2D depth-function maps (issue 15): FOM rings on sheets, moments leak on layers.
PLUME_SCENE = SCENE_DIR / "plume.toml"
BREAK_SCENES = {"sheets": SCENE_DIR / "sheets.toml", "layers": SCENE_DIR / "layers.toml"}

DEFAULT_FRAMES = 100
DEFAULT_WARMUP = 20
QUICK_FRAMES = 3
QUICK_WARMUP = 1

# The talk's "8K large particles" on the default scene ("large": the bench's radius).
DENSE_PARTICLES = {"particles.count": TALK.particles, "particles.radius": 0.6}
# PSM suite: no SSAO, a small image and shadow map, so the PSM's own passes dominate.
PSM_FIXED = {"ssao.enabled": False, "render.size": (320, 200), "render.shadow_map_size": 512, "psm.keep_local": False,
             "psm.coverage_tiles": TALK.coverage_tiles}  # the talk's mask; FINER_TILES are swept beside it
# SSAO suite: no particles, no particle shadows, no blur (the talk's numbers have none).
SSAO_FIXED = {"psm.mode": "off", "particles.count": 0, "ssao.enabled": True, "ssao.blur": False}
# The talk's PSM configuration (its tables).
TALK_PSM = {"psm.mode": "psm", "psm.resolution": TALK.psm_resolution, "psm.depth": TALK.psm_depth, "psm.format": "rgba8"}
# The SSAO kernel at which this run is compared with the talk's tables: the talk states neither
# radius nor sample count, so these are the bench's choice.
SSAO_COMPARED = {"ssao.radius_px": 128.0, "ssao.samples": 16}
TALK_SIZES = tuple(TALK.ssao)  # the talk's screen sizes
# Beyond the L2 (issue 14 item 3): an 8K depth buffer (133 MB R32F) does not fit an H100's 50 MB.
BEYOND_L2_SIZE = (7680, 4320)
# Where the compute AO step's work-group shape and sample order are swept, per interleave factor
# (issue 14 item 2: "tuned per interleave factor, measured, not guessed"): inside and beyond the L2.
TUNING_SIZES = ((2560, 1600), BEYOND_L2_SIZE)
GROUP_SHAPES = ("8x4", "8x8", "16x4", "16x8", "32x2", "32x4")
SAMPLE_ORDERS = ("spiral", "rows", "angle")
FINER_TILES = (16, 32)  # psm.coverage_tiles beside the talk's
VOXELIZE = ("raster", "compute", "binned")  # psm.voxelize: the talk's, global atomics, binned (issue 13)
# Issue 13's extremes of particle size: many small ones, and few that each cover most of the grid.
PARTICLE_EXTREMES = ({"particles.count": 1_000_000, "particles.radius": 0.05},
                     {"particles.count": TALK.particles, "particles.radius": 5.0})
# Particles suite (issue 12): the GPU bounds, volume fit and sort (steps particles.bounds,
# particles.fit, particles.sort, beside particles.draw) as the count grows, at the talk's PSM
# with the compute voxelization and small particles (the radius 0.05), no SSAO.
PARTICLE_COUNTS = (8192, 100_000, 1_000_000)
# The GPU steps that replaced the CPU's per-particle work; their per-frame sum is the row's
# "particles.steps" total (the "update + bounds + fit + sort" target, less the update).
PARTICLE_STEPS = ("particles.bounds", "particles.fit", "particles.sort")
PARTICLE_COUNTS_QUICK = (1024, 5000)
PARTICLES_FIXED = {**PSM_FIXED, **TALK_PSM, "psm.voxelize": "compute", "psm.coverage": True, "particles.radius": 0.05}
# Off-screen particles and the compute tiled blend (issue 16 items 1-3): particles.resolution (and
# edge refinement) x particles.blend x screen size x load (the talk's 8K large particles; 1M
# small ones), the full-res raster draw beside them. The tiled blend's steps are particles.bin
# and particles.blend (in place of particles.draw).
OFFSCREEN_SIZES = ((1920, 1080), (1920, 1200))
# The steps that draw the particles into the image, on every path: their per-frame sum is a row's
# "particles.path" total (issue 16's particle cost; the sort and the fit are issue 12's steps).
PATH_STEPS = ("particles.draw", "particles.bin", "particles.blend", "particles.downsample_depth", "particles.upsample",
              "particles.edge_refine")
OFFSCREEN_LOADS = (DENSE_PARTICLES, {"particles.count": 1_000_000, "particles.radius": 0.05})
OFFSCREEN_PATHS = tuple({"particles.resolution": r, "particles.edge_refine": e, "particles.blend": b}
                        for r, e, b in (("full", False, "raster"), ("full", False, "tiled"),
                                        *((r, e, "raster") for r in ("half", "quarter") for e in (False, True)),
                                        ("half", True, "tiled"), ("quarter", True, "tiled")))
# particles.expand = vertex (vertex pulling, no geometry shader: app/passes/particles.py) beside the
# geometry-shader quads of the full-res raster path, at each load and size: the twin of that path.
VERTEX_QUADS = {**OFFSCREEN_PATHS[0], "particles.expand": "vertex"}
# psm.fetch = vertex (the particle shadow fetched at the vertices of the quad tessellated into
# psm.fetch_grid^2 cells, as the talk does in the domain shader) and = particle (once, at the
# centre) beside the per-pixel fetch of the full-res raster path: its twins, with their error.
SHADOW_PER_VERTEX = {**OFFSCREEN_PATHS[0], "psm.fetch": "vertex"}
# ... its quads pulled by the vertex shader (6 vertices a cell) instead of the geometry shader's
# 40-vertex strips, which NVIDIA's geometry stage may serialize: which of the two feeds it faster
SHADOW_PER_VERTEX_PULLED = {**SHADOW_PER_VERTEX, "particles.expand": "vertex"}
SHADOW_PER_PARTICLE = {**OFFSCREEN_PATHS[0], "psm.fetch": "particle"}
# particles.upsample_path = compute beside the blended upsample of the refined half- and
# quarter-res raster paths: their twins (the same image within a float16 step).
UPSAMPLE_COMPUTE = tuple({"particles.resolution": r, "particles.edge_refine": True, "particles.blend": "raster",
                          "particles.upsample_path": "compute"} for r in ("half", "quarter"))

# Screen suite (issue 16 item 4): the composite and output passes by path (fragment, and compute
# in every work-group shape) on the default frame (its PSM, its particles, SSAO 4x4 compute), at
# the sizes the frame targets and the talk's SSAO use; each row times both passes.
SCREEN_SIZES = ((1920, 1080), (2560, 1600))
SCREEN_GROUP_SHAPES = SCHEMA_BY_KEY["render.screen_group_shape"].choices
SCREEN_FIXED = {"ssao.path": "compute", "ssao.interleave": 4}
SCREEN_PATH_KEYS = ("render.gbuffer_path", "render.composite_path", "render.output_path")
# Swept one group at a time, the other keys on fragment: composite and output together, the
# G-buffer alone (its "equal output" is judged differently: app/bench/screen.py).
SCREEN_PATH_GROUPS = (("render.composite_path", "render.output_path"), ("render.gbuffer_path",))

# Frame suite (issues 12 and 16, their whole-frame targets): the default scene's whole frame at
# 1920x1080 with the talk's PSM and SSAO 4x4 on the compute path, at the talk's 8K large particles
# and 1M small ones, on the particle paths of FRAME_PATHS; each row also times its passes alone
# (serialized: the GPU idle before each scope) beside the pipelined frame.
FRAME_SIZE = (1920, 1080)
FRAME_FIXED = {**TALK_PSM, "ssao.enabled": True, "ssao.interleave": 4, "ssao.path": "compute"}
# full raster / tiled, half and quarter refined, half tiled; full raster with the shadow per vertex
# and per particle
FRAME_PATHS = (*(OFFSCREEN_PATHS[i] for i in (0, 1, 3, 5, 6)), SHADOW_PER_VERTEX, SHADOW_PER_PARTICLE)
# The full-res raster and tiled rows once more with every full-screen pass on its compute path
# (8x8 groups): the whole frame as the screen suite's measurements may set its defaults (with the
# tiled blend, a frame whose every full-resolution pass is compute), measured, not summed.
FRAME_SCREEN_COMPUTE = {**dict.fromkeys(SCREEN_PATH_KEYS, "compute"), "render.screen_group_shape": "8x8"}
SERIALIZED_FRAMES = 10
# The suites whose rows get one counted frame (app/bench/measure.py counted_samples): those whose
# raster particle draws the fill-rate table reads (app/bench/fill_rate.py).
COUNTED_SUITES = ("particles", "frame")

# The settings a result row reports as swept (results.csv has a column for each), in order.
SWEPT_KEYS = ("render.size", "particles.count", "psm.mode", "psm.voxelize", "psm.resolution", "psm.depth",
              "psm.format", "psm.coverage", "psm.coverage_tiles", "psm.clear", "psm.fetch", "psm.fetch_grid", "fom.coefficients", "fom.window",
              "fom.resolution", "psm.map_accumulate", "moments.basis", "moments.count", "moments.precision", "moments.quantize", "moments.resolution", "ssao.interleave", "ssao.path", "ssao.layer_fetch",
              "ssao.fused_interleave", "ssao.normal_fetch", "ssao.group_shape", "ssao.sample_order", "ssao.radius_px",
              "ssao.samples", "particles.resolution", "particles.edge_refine", "particles.blend", "particles.expand",
              *SCREEN_PATH_KEYS,
              "render.screen_group_shape")


@dataclass(frozen=True)
class Config:
    suite: str
    scene: str  # "dense" | "sparse" | "default": see BenchScenes
    overrides: tuple  # ((key, value), ...) over the scene's settings

    @property
    def values(self) -> dict:
        return dict(self.overrides)


def _grid(suite, scene, fixed, axes: dict) -> list[Config]:
    keys = list(axes)
    out = []
    for combo in np.ndindex(*(len(axes[k]) for k in keys)):
        vals = {k: axes[k][i] for k, i in zip(keys, combo)}
        out.append(Config(suite, scene, tuple({**fixed, **vals}.items())))
    return out


# The moments variants of issue 15 the bench measures beside 4 power moments: 8 power moments,
# 2 and 4 trigonometric ones, and the quantization transform in float16 (biases: their tests').
MOMENTS_VARIANTS = tuple({"moments.basis": b, "moments.count": n, "moments.precision": p, "moments.bias": bias,
                          "moments.quantize": q}
                         for b, n, p, bias, q in (("power", 8, "float32", 5e-5, False),
                                                  ("trigonometric", 4, "float32", 5e-5, False),
                                                  ("trigonometric", 8, "float32", 5e-5, False),
                                                  ("trigonometric", 4, "float16", 5e-5, False),
                                                  ("power", 4, "float16", 5e-5, True)))

def _quick_psm_configs() -> list[Config]:
    dense = {**PSM_FIXED, **DENSE_PARTICLES, "particles.count": 1024, "render.size": (96, 60)}
    sparse = {**PSM_FIXED, "render.size": (96, 60)}
    base = {"psm.mode": "psm", "psm.resolution": 64, "psm.depth": 32, "psm.format": "rgba8"}
    return (_grid("psm", "dense", {**dense, **base}, {"psm.voxelize": VOXELIZE,
                                                       "psm.coverage": (False, True)})
            + [Config("psm", "sparse", tuple({**sparse, **base, "psm.coverage": True}.items())),
               Config("psm", "dense", tuple({**dense, "psm.mode": "external", "psm.resolution": 64}.items())),
               Config("psm", "dense", tuple({**dense, "psm.mode": "fom", "fom.resolution": 64, "fom.coefficients": 4}.items())),
               Config("psm", "dense", tuple({**dense, "psm.mode": "moments", "moments.resolution": 64}.items())),
               Config("psm", "dense", tuple({**dense, "psm.mode": "moments", "moments.resolution": 64,
                                             **MOMENTS_VARIANTS[2]}.items()))])


def technique_configs(scene: str, fixed: dict) -> list[Config]:
    """FOM and the moments beside the PSM and the external map (issue 15): one Pareto front."""
    return (_grid("psm", scene, {**fixed, "psm.mode": "fom"},
                  {"fom.resolution": (128, 256, 512), "fom.coefficients": (2, 4, 8), "fom.window": ("none", "hanning")})
            # float16 needs the larger bias (MBOIT's order of magnitude; app/settings.py)
            + [cfg for precision, bias in (("float32", 5e-7), ("float16", 5e-5))
               for cfg in _grid("psm", scene, {**fixed, "psm.mode": "moments", "moments.precision": precision,
                                               "moments.bias": bias}, {"moments.resolution": (128, 256, 512)})]
            + [cfg for variant in MOMENTS_VARIANTS
               for cfg in _grid("psm", scene, {**fixed, "psm.mode": "moments", **variant},
                                {"moments.resolution": (128, 256, 512)})])



# The FOM rows whose psm.map_accumulate pair decides that default (app/bench/defaults.py).
MAP_DECISION = {"psm.mode": "fom", "fom.resolution": 256, "fom.coefficients": 4, "fom.window": "none"}


def map_path_configs(scene: str, fixed: dict) -> list[Config]:
    """psm.map_accumulate=binned (the 2D maps summed in compute) beside technique_configs' raster
    rows at 256²: FOM at K = 2, 4, 8, the moments in both precisions and every variant."""
    binned = {**fixed, "psm.map_accumulate": "binned"}
    return (_grid("psm", scene, {**binned, "psm.mode": "fom", "fom.resolution": 256, "fom.window": "none"},
                  {"fom.coefficients": (2, 4, 8)})
            + [Config("psm", scene, tuple({**binned, "psm.mode": "moments", "moments.resolution": 256,
                                           "moments.precision": p, "moments.bias": b}.items()))
               for p, b in (("float32", 5e-7), ("float16", 5e-5))]
            + [Config("psm", scene, tuple({**binned, "psm.mode": "moments", "moments.resolution": 256, **v}.items()))
               for v in MOMENTS_VARIANTS])


def psm_configs(quick: bool) -> list[Config]:
    if quick:
        return _quick_psm_configs()
    out = []
    for scene, fixed in (("dense", {**PSM_FIXED, **DENSE_PARTICLES}), ("sparse", dict(PSM_FIXED))):
        out += _grid("psm", scene, {**fixed, "psm.mode": "psm"},
                     {"psm.voxelize": VOXELIZE, "psm.resolution": (128, 256, 512),
                      "psm.depth": (64, 128, 256), "psm.format": ("rgba8", "optical_depth"),
                      "psm.coverage": (False, True)})
        # Finer coverage masks than the talk's (psm.coverage_tiles).
        out += _grid("psm", scene, {**fixed, **TALK_PSM, "psm.coverage": True},
                     {"psm.voxelize": ("raster", "compute"), "psm.coverage_tiles": FINER_TILES})
        out += _grid("psm", scene, {**fixed, "psm.mode": "external"}, {"psm.resolution": (128, 256, 512)})
        out += technique_configs(scene, fixed) + map_path_configs(scene, fixed)
        # A raster clear (a naive implementation's) beside the compute one.
        out += _grid("psm", scene, {**fixed, **TALK_PSM, "psm.voxelize": "raster", "psm.clear": "raster"},
                     {"psm.coverage": (False, True)})
    # The compute paths at the extremes of particle size (the raster one's blended fill of 1M
    # or screen-covering quads says nothing new), the talk's PSM, coverage on.
    for extreme in PARTICLE_EXTREMES:
        out += _grid("psm", "dense", {**PSM_FIXED, **DENSE_PARTICLES, **TALK_PSM, **extreme, "psm.coverage": True},
                     {"psm.voxelize": ("compute", "binned")})
        out += _grid("psm", "dense", {**PSM_FIXED, **DENSE_PARTICLES, **extreme, **MAP_DECISION},
                     {"psm.map_accumulate": ("raster", "binned")})
    # The scenes made to break FOM and the moments: every technique on them.
    for scene in BREAK_SCENES:
        fixed = dict(PSM_FIXED)
        out += _grid("psm", scene, {**fixed, "psm.mode": "psm", "psm.voxelize": "compute", "psm.coverage": True},
                     {"psm.resolution": (128, 256), "psm.depth": (128, 256), "psm.format": ("rgba8", "optical_depth")})
        out += _grid("psm", scene, {**fixed, "psm.mode": "external"}, {"psm.resolution": (256,)})
        out += technique_configs(scene, fixed)
    # Where particles fetch their self-shadow (the talk fetches per vertex to save work): the
    # cost shows in the particles pass, at a screen size where particle fill matters.
    out += _grid("psm", "dense", {**PSM_FIXED, **DENSE_PARTICLES, **TALK_PSM, "psm.voxelize": "compute",
                                  "render.size": (1920, 1200)},
                 {"psm.fetch": ("pixel", "vertex", "particle")})
    return compared_first(out, _psm_tier)


def compared_first(configs: list, tier) -> list:
    """``configs`` stably reordered by ``tier`` (0 first): the configurations the talk's tables and
    the targets read run before the rest of the sweep, so a run cut short by a time limit (the
    GPU machine's, per command) still judges the targets."""
    return sorted(configs, key=tier)


def _psm_tier(cfg: Config) -> int:
    """0: PSM at the talk's size or its extreme one, on the talk's load (8K large particles, dense)
    or the sparse scene: what the talk's table and the PSM targets read; and the FOM pair that
    decides psm.map_accumulate (app/bench/defaults.py)."""
    v = cfg.values
    sizes = ((TALK.psm_resolution, TALK.psm_depth), (TALK.extreme_resolution, TALK.extreme_depth))
    talk_size = (v.get("psm.resolution"), v.get("psm.depth")) in sizes
    talk_load = cfg.scene == "sparse" or (cfg.scene == "dense" and v.get("particles.radius") == DENSE_PARTICLES["particles.radius"])
    map_pair = (cfg.scene == "dense" and v.get("particles.radius") == DENSE_PARTICLES["particles.radius"]
                and all(v.get(k) == x for k, x in MAP_DECISION.items()))
    return 0 if (v.get("psm.mode") == "psm" and talk_size and talk_load) or map_pair else 1


def _ssao_tier(cfg: Config) -> int:
    """0: the compared kernel at the talk's sizes (its tables, the SSAO targets); 1: the compared
    kernel elsewhere (beyond the L2); 2: the rest (kernels, tuning)."""
    v = cfg.values
    compared = all(v.get(k) == x for k, x in SSAO_COMPARED.items())
    if compared and tuple(v["render.size"]) in TALK_SIZES:
        return 0
    return 1 if compared else 2


def _quick_ssao_configs() -> list[Config]:
    fixed = {**SSAO_FIXED, "render.size": (128, 80), "ssao.radius_px": 16.0, "ssao.samples": 8}
    return (_grid("ssao", "default", fixed, {"ssao.interleave": (1, 4), "ssao.path": ("raster", "compute")})
            + _grid("ssao", "default", {**fixed, "ssao.path": "compute", "ssao.interleave": 4},
                    {"ssao.normal_fetch": ("full",), "ssao.group_shape": ("32x2",), "ssao.sample_order": ("rows",)}))


def _tuning_configs() -> list[Config]:
    """Compute, the compared kernel, per interleave factor: every work-group shape (the tuned
    order), then every sample order (the tuned shape), one at a time."""
    fixed = {**SSAO_FIXED, **SSAO_COMPARED, "ssao.path": "compute", "ssao.layer_fetch": "texture",
             "ssao.fused_interleave": False}
    axes = {"render.size": TUNING_SIZES, "ssao.interleave": (1, 2, 4)}
    return (_grid("ssao", "default", fixed, {**axes, "ssao.group_shape": GROUP_SHAPES})
            + _grid("ssao", "default", fixed, {**axes, "ssao.sample_order": SAMPLE_ORDERS}))


def _beyond_l2_configs() -> list[Config]:
    """7680x4320, compute, the compared kernel: full-res, 2x2, 4x4, separate and fused (issue 14
    item 3), and the interleaved ones with the full-res normal fetch of before and with
    octahedral normal layers (item 2), also at the talk's sizes."""
    fixed = {**SSAO_FIXED, **SSAO_COMPARED, "ssao.path": "compute", "ssao.layer_fetch": "texture"}
    return (_grid("ssao", "default", {**fixed, "render.size": BEYOND_L2_SIZE, "ssao.fused_interleave": False},
                  {"ssao.interleave": (1, 2, 4)})
            + _grid("ssao", "default", {**fixed, "render.size": BEYOND_L2_SIZE, "ssao.fused_interleave": True},
                    {"ssao.interleave": (2, 4)})
            + _grid("ssao", "default", {**fixed, "ssao.fused_interleave": False},
                    {"ssao.normal_fetch": ("full", "layers_oct"), "render.size": (*TALK_SIZES, BEYOND_L2_SIZE),
                     "ssao.interleave": (2, 4)}))


def ssao_configs(quick: bool) -> list[Config]:
    if quick:
        return _quick_ssao_configs()
    kernels = {"ssao.radius_px": (32.0, 128.0), "ssao.samples": (8, 16, 32)}
    return compared_first(_full_ssao_configs(kernels), _ssao_tier)


def _full_ssao_configs(kernels: dict) -> list[Config]:
    return (_grid("ssao", "default", {**SSAO_FIXED, "ssao.layer_fetch": "texture", "ssao.fused_interleave": False},
                  {"render.size": TALK_SIZES, "ssao.interleave": (1, 2, 4), "ssao.path": ("raster", "compute"),
                   **kernels})
            # The compute AO step reading the layers through storage-buffer loads instead of textures.
            + _grid("ssao", "default", {**SSAO_FIXED, "ssao.path": "compute", "ssao.layer_fetch": "buffer",
                                        "ssao.fused_interleave": False},
                    {"render.size": TALK_SIZES, "ssao.interleave": (2, 4), **kernels})
            # ... and with STEP 3 folded into the AO step's stores.
            + _grid("ssao", "default", {**SSAO_FIXED, "ssao.path": "compute", "ssao.layer_fetch": "texture",
                                        "ssao.fused_interleave": True},
                    {"render.size": TALK_SIZES, "ssao.interleave": (2, 4), **kernels})
            + _beyond_l2_configs() + _tuning_configs())


def particle_configs(quick: bool) -> list[Config]:
    fixed = {**PARTICLES_FIXED, "render.size": (96, 60), "psm.resolution": 64, "psm.depth": 32} if quick else PARTICLES_FIXED
    return (_grid("particles", "default", fixed, {"particles.count": PARTICLE_COUNTS_QUICK if quick else PARTICLE_COUNTS})
            + _offscreen_configs(fixed, quick))


def _offscreen_configs(fixed: dict, quick: bool) -> list[Config]:
    sizes = ((97, 61),) if quick else OFFSCREEN_SIZES
    loads = ({**DENSE_PARTICLES, "particles.count": 1024},) if quick else OFFSCREEN_LOADS
    return [Config("particles", "default", tuple({**fixed, **load, "render.size": size, **path}.items()))
            for load in loads for size in sizes
            for path in (OFFSCREEN_PATHS[0], VERTEX_QUADS, SHADOW_PER_VERTEX, SHADOW_PER_VERTEX_PULLED, SHADOW_PER_PARTICLE,
                         *OFFSCREEN_PATHS[1:], *UPSAMPLE_COMPUTE)]


def screen_configs(quick: bool) -> list[Config]:
    """Per size: every pass on the fragment path, then each of SCREEN_PATH_GROUPS on the compute
    path in each work-group shape (render.screen_group_shape), the others on fragment; the
    quick sweep at an odd size on a small PSM, one shape."""
    fixed = {**SCREEN_FIXED, "psm.resolution": 64, "psm.depth": 32, "particles.count": 1024} if quick else SCREEN_FIXED
    shapes = SCREEN_GROUP_SHAPES[:1] if quick else SCREEN_GROUP_SHAPES
    variants = [(dict.fromkeys(SCREEN_PATH_KEYS, "fragment"), "8x8")]
    variants += [({k: "compute" if k in group else "fragment" for k in SCREEN_PATH_KEYS}, g)
                 for group in SCREEN_PATH_GROUPS for g in shapes]
    return [Config("screen", "default", tuple({**fixed, "render.size": size, **paths,
                                               "render.screen_group_shape": group}.items()))
            for size in (((97, 61),) if quick else SCREEN_SIZES) for paths, group in variants]


def frame_configs(quick: bool) -> list[Config]:
    """The whole default frame per particle load and path, then per load the full-res raster and
    tiled paths with the screen passes on compute (FRAME_SCREEN_COMPUTE); the quick sweep at an
    odd size."""
    if quick:
        fixed, size, loads = {**FRAME_FIXED, "psm.resolution": 64, "psm.depth": 32}, (97, 61), ({**DENSE_PARTICLES, "particles.count": 1024},)
    else:
        fixed, size, loads = FRAME_FIXED, FRAME_SIZE, OFFSCREEN_LOADS
    paths = FRAME_PATHS[:2] if quick else FRAME_PATHS
    rows = [(load, path) for load in loads for path in paths]
    # last, so a cut run loses these first: the full-res raster and tiled frames with the screen passes on compute
    rows += [(load, {**path, **FRAME_SCREEN_COMPUTE}) for load in loads for path in FRAME_PATHS[:2]]
    return demo_configs(quick) + [Config("frame", "default", tuple({**fixed, **load, "render.size": size, **path}.items()))
                                  for load, path in rows]


# The frame a user gets (issue 30's targets): `make run`'s settings, every path key auto (resolved
# from this GPU's profile), at FRAME_SIZE: the default scene as it is, with 1M particles of radius
# 0.05, and the plume scene; measured first, so a cut run keeps them.
DEMO_SCENES = ("demo", "plume")
DEMO_LOADS = (("demo", {}), ("demo", {"particles.count": 1_000_000, "particles.radius": 0.05}), ("plume", {}))


def demo_configs(quick: bool) -> list[Config]:
    auto = {k: AUTO for k in PATH_KEY_BY_NAME}
    size = (97, 61) if quick else FRAME_SIZE
    loads = DEMO_LOADS[:1] if quick else DEMO_LOADS
    extra = {"psm.resolution": 64, "psm.depth": 32} if quick else {}
    return [Config("frame", scene, tuple({**auto, **extra, **load, "render.size": size}.items())) for scene, load in loads]


def cpu_counts(quick: bool) -> tuple:
    return (2048,) if quick else (8192, 100_000, 1_000_000)


def expected_work(suites, quick: bool) -> dict:
    """{suite: how many configurations it measures}."""
    sweeps = {"psm": psm_configs, "ssao": ssao_configs, "particles": particle_configs, "screen": screen_configs,
              "frame": frame_configs, "cpu": cpu_counts}
    return {suite: len(sweeps[suite](quick)) for suite in sweeps if suite in suites}


def label_of(values: dict, suite: str, scene: str) -> str:
    v = values.get
    if suite == "psm":
        if v("psm.mode") == "external":
            return f"{scene} external {v('psm.resolution')}²"
        sized = f" {v('particles.count')} particles r={v('particles.radius'):g}" if (
            scene == "dense" and v("particles.radius") not in (None, DENSE_PARTICLES["particles.radius"])) else ""
        binned = " binned" if v("psm.map_accumulate") == "binned" else ""
        if v("psm.mode") == "fom":
            return f"{scene} fom K={v('fom.coefficients')} {v('fom.window')} {v('fom.resolution')}²{binned}{sized}"
        if v("psm.mode") == "moments":
            name = variant_label(v("moments.basis") or "power", v("moments.count") or 4, bool(v("moments.quantize")))
            return f"{scene} {name} {v('moments.precision')} {v('moments.resolution')}²{binned}{sized}"
        extra = " coverage" if v("psm.coverage") else ""
        extra += f"{v('psm.coverage_tiles')}²" if v("psm.coverage") and v("psm.coverage_tiles") != TALK.coverage_tiles else ""
        extra += " raster-clear" if v("psm.clear") == "raster" and v("psm.voxelize") != "compute" else ""
        extra += f" fetch-{v('psm.fetch')}" if v("psm.fetch") else ""
        extra += sized  # PARTICLE_EXTREMES
        return f"{scene} {v('psm.resolution')}²x{v('psm.depth')} {v('psm.format')} {v('psm.voxelize')}-voxelize{extra}"
    if suite == "ssao":
        w, h = v("render.size")
        n = v("ssao.interleave")
        mode = "full-res" if n == 1 else f"{n}x{n}"
        variant = v("ssao.path") == "compute" and n > 1
        fetch = " buffer-loads" if variant and v("ssao.layer_fetch") == "buffer" else ""
        fetch += " fused" if variant and v("ssao.fused_interleave") else ""
        fetch += {"full": " full-res-normals", "layers_oct": " oct-normals"}.get(v("ssao.normal_fetch"), "") if n > 1 else ""
        fetch += f" group-{v('ssao.group_shape')}" if v("ssao.path") == "compute" and not at_reference(values, "ssao.group_shape") else ""
        fetch += f" order-{v('ssao.sample_order')}" if not at_reference(values, "ssao.sample_order") else ""
        return f"{w}x{h} {mode} {v('ssao.path')}{fetch} r{v('ssao.radius_px'):g} s{v('ssao.samples')}"
    if suite == "screen":
        w, h = v("render.size")
        paths = " ".join(f"{k.split('.')[1].removesuffix('_path')}-{v(k)}" for k in SCREEN_PATH_KEYS)
        group = f" group-{v('render.screen_group_shape')}" if "compute" in (v(k) for k in SCREEN_PATH_KEYS) else ""
        return f"{w}x{h} {paths}{group}"
    w, h = v("render.size")
    res = v("particles.resolution") or "full"
    refine = " edge-refine" if v("particles.edge_refine") and res != "full" else ""
    radius = f" r{v('particles.radius'):g}" if v("particles.radius") is not None else ""
    tiled = " tiled" if v("particles.blend") == "tiled" else ""
    raster_draw = not tiled or bool(refine)  # the tiled blend's edge re-draw is a raster draw
    quads = " vertex-quads" if v("particles.expand") == "vertex" and raster_draw else ""
    shadow = {"particle": " shadow-per-particle",
              "vertex": f" shadow-per-vertex-{v('psm.fetch_grid')}x{v('psm.fetch_grid')}"}.get(v("psm.fetch"), "")
    screen = f" screen-compute-{v('render.screen_group_shape')}" if any(v(k) == "compute" for k in SCREEN_PATH_KEYS) else ""
    screen += " upsample-compute" if v("particles.upsample_path") == "compute" and res != "full" else ""
    count = f"{scene} scene, auto paths:" if scene in DEMO_SCENES else f"{v('particles.count')} particles"
    if scene in DEMO_SCENES and v("particles.count") is not None:
        count = f"{scene} scene {v('particles.count')} particles, auto paths:"
    return f"{count}{radius} {w}x{h} {res}-res{refine}{tiled}{quads}{shadow}{screen}"


class BenchScenes:
    """The scenes of the sweeps and the user's layer (--preset, --set, --time, --size), which
    is applied over every configuration."""

    def __init__(self, args):
        self.args = args
        main = Path(getattr(args, "scene", None) or DEFAULT_SCENE)
        self.scenes = {"default": load_scene(main), "dense": load_scene(main), "sparse": load_scene(SPARSE_SCENE),
                       "demo": load_scene(main), "plume": load_scene(PLUME_SCENE),
                       **{name: load_scene(path) for name, path in BREAK_SCENES.items()}}

    def settings(self, cfg: Config, resolution=None):
        """No ``auto`` left: a key the sweep or ``--set`` says auto resolves for this GPU (app/profile.py),
        one left at its default takes its reference path: a suite measures what it names on any GPU."""
        layered = layered_settings(self.scenes[cfg.scene].settings, sweep=cfg.values,
                                   sweep_where=f"bench {cfg.suite} sweep", **user_layer(self.args))
        asked = {k for k, v in cfg.values.items() if v == AUTO}
        asked |= {a.split("=", 1)[0].strip() for a in user_layer(self.args).get("assignments", ())
                  if "=" in a and a.split("=", 1)[1].strip().lower() == AUTO}
        out, _ = resolve(layered, resolution, only=asked)
        return resolve(out, None)[0]


def json_value(v):
    """A setting's value as results.json holds it (tuples as lists, no NaN or infinity)."""
    if isinstance(v, tuple):
        return list(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def plain_settings(s) -> dict:
    return {k: json_value(v) for k, v in s.as_dict().items()}


def swept_values(values: dict) -> dict:
    """The SWEPT_KEYS of a configuration's settings, as results.json holds them."""
    return {k: json_value(values[k]) for k in SWEPT_KEYS}
