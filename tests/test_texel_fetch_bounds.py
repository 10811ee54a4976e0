"""No texelFetch outside its texture. GL 4.5 (11.1.3.2) leaves a texelFetch at a coordinate
outside the level, or of a level the texture does not have, undefined; llvmpipe returns zero,
and a shader that fetches a neighbour past the image's edge (a blur, an upsample, a tap of the
SSAO grid) then looks right here whatever NVIDIA returns there.

So each texelFetch in every program's final source is replaced by a checked one: the same fetch,
and, where its coordinate or level is out of range, a bit for its call site set in a storage
buffer (tests/shader_checks.py). Each frame variant of
test_frame_hazards.py renders two frames with every debug view; no site may have set its bit.
The first test shows a fetch one texel past the edge caught, and the same fetch clamped not."""
from __future__ import annotations

import re

import numpy as np
import pytest

from shader_checks import installed, run_checked, wrong_in_random_walk, wrong_in_variant
from test_frame_hazards import VARIANTS

_FETCH = re.compile(r"\btexelFetch\s*\(")
# (sampler type, coordinate type, return type) of every texelFetch overload psmlab's shaders can call
_OVERLOADS = [("sampler2D", "ivec2", "vec4"), ("sampler2DArray", "ivec3", "vec4"), ("sampler3D", "ivec3", "vec4"),
              ("usampler2D", "ivec2", "uvec4"), ("usampler2DArray", "ivec3", "uvec4"), ("isampler2D", "ivec2", "ivec4"),
              ("isampler2DArray", "ivec3", "ivec4")]
CHECKED_FETCHES = "".join(
    f"{result} psmlab_fetch(int site, {sampler} s, {coord} p, int lod) {{\n"
    "    bool bad_lod = lod < 0 || lod >= textureQueryLevels(s);\n"
    f"    psmlab_mark(site, bad_lod || any(lessThan(p, {coord}(0))) || any(greaterThanEqual(p, textureSize(s, bad_lod ? 0 : lod))));\n"
    "    return texelFetch(s, p, lod);\n}\n" for sampler, coord, result in _OVERLOADS)


def _checked(line: str, site, text: str) -> str:
    return _FETCH.sub(lambda _: f"psmlab_fetch({site()}, ", line)


@pytest.fixture
def fetch_check(ctx, monkeypatch):
    with installed(ctx, monkeypatch, _checked, CHECKED_FETCHES, _FETCH.search) as check:
        yield check


def test_the_check_catches_a_fetch_past_the_edge(ctx, fetch_check, tmp_path):
    tex = ctx.texture((4, 4), 1, np.arange(16, dtype=np.float32).tobytes(), dtype="f4")
    out = ctx.buffer(reserve=16 * 4)

    def setup(program):
        tex.use(0)
        program["u_tex"] = 0
        out.bind_to_storage_buffer(1)

    found = {}
    for name, coord in (("past", "ivec2(gl_LocalInvocationID.xy) + ivec2(1, 0)"),
                        ("clamped", "min(ivec2(gl_LocalInvocationID.xy) + ivec2(1, 0), ivec2(3))")):
        found[name] = run_checked(ctx, fetch_check, tmp_path, f"fetch_{name}.comp",
                                  "layout(local_size_x = 4, local_size_y = 4) in;\nuniform sampler2D u_tex;\n"
                                  "layout(std430, binding = 1) writeonly buffer Out { float o[]; };\n"
                                  f"void main() {{ o[gl_LocalInvocationIndex] = texelFetch(u_tex, {coord}, 0).r; }}\n",
                                  (1, 1), setup)
    tex.release()
    out.release()
    assert found["past"] == ["shaders/fetch_past.comp:4"]
    assert found["clamped"] == []


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_no_texel_fetch_outside_its_texture(ctx, default_scene, fetch_check, variant):
    assert wrong_in_variant(ctx, default_scene, fetch_check, variant) == []


@pytest.mark.parametrize("seed", [3])
def test_no_texel_fetch_outside_its_texture_on_a_random_walk_through_the_settings(ctx, default_scene, fetch_check, seed):
    assert wrong_in_random_walk(ctx, default_scene, fetch_check, seed) == []
