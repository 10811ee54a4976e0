"""barrier() only in uniform control flow, in every variant of every compute shader's final
source (app/gpu/programs.py expands it): glsl_flow.py says what is checked and why llvmpipe
cannot show it. The first tests show the check catching each pattern, and passing its uniform
twins."""
import itertools

import pytest

import app.bench.probes  # noqa: F401 (each of these declares the gen/ includes its shaders use)
import app.particles.fit  # noqa: F401
import app.shadows.external.technique  # noqa: F401
import app.shadows.fom.technique  # noqa: F401
from app.shadows.moments.technique import VARIANT_INCLUDE, VARIANTS as MOMENTS_VARIANTS
import app.renderer  # noqa: F401
import app.shadows.sampling  # noqa: F401
from app.gpu.programs import ShaderLibrary
from glsl_flow import Flow, preprocess

HEAD = "layout(local_size_x = 64) in;\nshared uint s[64];\nuniform int u_n;\n"


def _violations(body: str, extra: str = "") -> list:
    return Flow(preprocess(HEAD + extra + body)).violations()


@pytest.mark.parametrize("body", [
    "void main() { uint t = gl_LocalInvocationIndex; if (t >= uint(u_n)) return; s[t] = t; barrier(); }",
    "void main() { if (gl_LocalInvocationIndex < 32u) { barrier(); } }",
    "void main() { uint t = gl_LocalInvocationIndex; for (uint k = 0u; k < t; ++k) barrier(); }",
    "void main() { bool in_range = gl_GlobalInvocationID.x < uint(u_n);\n"
    " for (int k = 0; k < u_n; ++k) { barrier(); s[0] = 1u; barrier(); if (!in_range) continue; s[1] = 2u; } }",
    "void wait() { barrier(); }\nvoid main() { uint v = 0u; if (gl_LocalInvocationID.x == 0u) v = 1u;"
    " if (v != 0u) wait(); }",
    "uint me() { return gl_LocalInvocationIndex; }\nvoid main() { while (me() < uint(u_n)) { barrier(); } }",
])
def test_the_check_finds_a_barrier_in_thread_dependent_flow(body):
    assert _violations(body)


@pytest.mark.parametrize("body", [
    "void main() { uint t = gl_LocalInvocationIndex; s[t] = t; barrier(); if (t >= uint(u_n)) return; s[t] += 1u; }",
    "void main() { for (uint h = 32u; h > 0u; h >>= 1u) { barrier(); if (gl_LocalInvocationIndex < h) s[0] += 1u; } }",
    "void main() { uint n = s[0]; barrier(); if (n == 0u) return; barrier(); }",
    "uint count(uint me) { uint n = s[3]; if (n == 0u) return 0u; s[me] = 0u; barrier(); return s[0]; }\n"
    "void main() { uint total = count(gl_LocalInvocationIndex); for (uint b = 0u; b < total; b += 64u) barrier(); }",
])
def test_the_check_passes_uniform_flow(body):
    assert _violations(body) == []


def test_the_preprocessor_keeps_the_branch_the_defines_pick():
    text = "#define A 1\n#if A && !B\nyes\n#elif A\nno1\n#else\nno2\n#endif\n#ifndef B\nb_undefined\n#endif\n"
    assert preprocess(text).split() == ["yes", "b_undefined"]


_PSM = [dict(zip(("PSM_OPTICAL_DEPTH", "PSM_COVERAGE", "PSM_FROM_ACCUM", "PSM_KEEP_LOCAL"), bits))
        for bits in itertools.product((0, 1), repeat=4)]
def _map_defines(channels: int, image_format: str, **more) -> dict:
    """shadows/depth_map/binned.comp's defines for a map of ``channels`` values (app/shadows/depth_map_binned.py)."""
    targets = -(-channels // 4)
    return {"MAP_TARGETS": targets, "MAP_CHANNELS": channels, "PSM_COVERAGE": 0,
            **{f"MAP_FORMAT_{t}": image_format for t in range(targets)}, **more}


_TECHNIQUES = ("shadows/psm/sample.glsl", "shadows/fom/sample.glsl", "shadows/external/sample.glsl",
               "shadows/off/sample.glsl")
VARIANTS = [
    *(("particles/" + f, {}, None) for f in ("bounds.comp", "fit.comp", "simulate.comp", "sort_keys.comp",
                                             "sort_scan.comp")),
    *(("particles/sort_digits.comp", {"SORT_SCATTER": s, "SORT_PASS": p}, None) for s in (0, 1) for p in (0, 1)),
    *(("particles/sort_tiles.comp", {"SORT_TILE_DOWN": d}, None) for d in (0, 1)),
    *((f"shadows/psm/{f}", d, None) for f in ("clear.comp", "voxelize.comp", "propagate.comp", "bin_scan.comp",
                                              "binned.comp") for d in _PSM),
    *(("shadows/psm/bin.comp", {**d, "BIN_SCATTER": s}, None) for d in _PSM for s in (0, 1)),
    *(("shadows/psm/voxelize.comp", {**d, "PSM_COUNT_SPLATS": 1}, None) for d in _PSM),  # the bench's count
    *(("shadows/depth_map/binned.comp", _map_defines(2 * k + 1, "rgba32f", FOM_TERMS=k),
       {"shadows/depth_map/contribution.glsl": "shadows/fom/contribution.glsl"}) for k in (1, 8)),
    *(("shadows/depth_map/binned.comp", _map_defines(count + 1, "rgba16f"),
       {"shadows/depth_map/contribution.glsl": "shadows/moments/contribution.glsl", VARIANT_INCLUDE: f"gen/{v.path}"})
      for (_, count, _), v in MOMENTS_VARIANTS.items()),
    *(("scene/particles_tiled_bin.comp", {"TILED_BIN_STEP": s}, None) for s in (0, 1, 2)),
    *(("scene/particles_tiled_blend.comp", {"TILED_TRANSMITTANCE": t, "PSM_FETCH_PER_PARTICLE": f},
       {"shadows/technique.glsl": g}) for t in (0, 1) for f in (0, 1) for g in _TECHNIQUES),
    *(("shadows/sample_points.comp", {}, {"shadows/technique.glsl": g}) for g in _TECHNIQUES),
    *(("ssao/deinterleave.glsl", {"SSAO_COMPUTE": 1, "SSAO_GRID": n, "SSAO_LAYER_NORMALS": ln,
                                  "SSAO_NORMALS_PACKED": pk, "SSAO_LAYER_BUFFER": lb}, None)
      for n in (2, 4) for ln in (0, 1) for pk in (0, 1) for lb in (0, 1)),
    *(("ssao/interleave.glsl", {"SSAO_COMPUTE": 1, "SSAO_GRID": n}, None) for n in (2, 4)),
    *(("ssao/blur.glsl", {"SSAO_COMPUTE": 1, "SSAO_BLUR_DIR_X": x, "SSAO_BLUR_DIR_Y": 1 - x}, None) for x in (0, 1)),
    *(("ssao/ao_main.glsl", {"SSAO_COMPUTE": 1, "SSAO_INTERLEAVED": i, "SSAO_FUSED_INTERLEAVE": f,
                             "SSAO_LAYER_BUFFER": b, "SSAO_AO_GROUP_X": 8, "SSAO_AO_GROUP_Y": 8}, None)
      for i in (0, 1) for f in (0, 1) for b in (0, 1)),
    *((f"scene/{f}", {"SCREEN_GROUP_X": 8, "SCREEN_GROUP_Y": 8}, {"shadows/technique.glsl": _TECHNIQUES[0]})
      for f in ("composite.comp", "output.comp")),
    ("scene/gbuffer.comp", {"SCREEN_GROUP_X": 8, "SCREEN_GROUP_Y": 8}, None),
    *(("scene/particles_upsample.comp", {"SCREEN_GROUP_X": 8, "SCREEN_GROUP_Y": 8, "PARTICLES_EDGE_REFINE": r}, None)
      for r in (0, 1)),
    ("bench/copy.comp", {"COPY_LOCAL_SIZE": 256}, None),
    ("bench/fetch.comp", {}, None),
    ("bench/atomics.comp", {}, None),
]


def test_every_compute_variant_reaches_its_barriers_in_uniform_control_flow():
    library = ShaderLibrary(None)  # expansion only: no GL
    found, with_barriers = [], 0
    for path, defines, includes in VARIANTS:
        flow = Flow(preprocess(library.expand(path, defines, includes).text))
        with_barriers += any(flow._sites(body) for _, body in flow.funcs.values())
        found += [f"{path} {defines}: {v}" for v in flow.violations()]
    assert with_barriers >= 9  # bounds, sort x3, bin_scan, binned, tiled blend, SSAO tiles: the check ran
    assert found == []
