"""No texelFetch outside its texture. GL 4.5 (11.1.3.2) leaves a texelFetch at a coordinate
outside the level, or of a level the texture does not have, undefined; llvmpipe returns zero,
and a shader that fetches a neighbour past the image's edge (a blur, an upsample, a tap of the
SSAO grid) then looks right here whatever NVIDIA returns there.

So each texelFetch in every program's final source is replaced by a checked one: the same fetch,
and, where its coordinate or level is out of range, a bit for its call site set in a storage
buffer (binding CHECK_BINDING, which psmlab never uses). Each frame variant of
test_frame_hazards.py renders two frames with every debug view; no site may have set its bit.
The first test shows a fetch one texel past the edge caught, and the same fetch clamped not."""
from __future__ import annotations

import re

import moderngl
import numpy as np
import pytest

from app.gpu import programs
from frame_bytes import frame_bytes
from test_frame_hazards import VARIANTS

CHECK_BINDING = 79  # of the 80 storage-buffer bindings llvmpipe has; psmlab's stay below 16
MAX_SITES = 4096
_FETCH = re.compile(r"\btexelFetch\s*\(")
# (sampler type, coordinate type, return type) of every texelFetch overload psmlab's shaders can call
_OVERLOADS = [("sampler2D", "ivec2", "vec4"), ("sampler2DArray", "ivec3", "vec4"), ("sampler3D", "ivec3", "vec4"),
              ("usampler2D", "ivec2", "uvec4"), ("usampler2DArray", "ivec3", "uvec4"), ("isampler2D", "ivec2", "ivec4"),
              ("isampler2DArray", "ivec3", "ivec4")]


def _checked_fetches() -> str:
    lines = [f"layout(std430, binding = {CHECK_BINDING}) buffer PsmlabFetchCheck {{ uint psmlab_outside[]; }};",
             "void psmlab_mark(int site, bool outside) {",
             "    if (outside) atomicOr(psmlab_outside[site / 32], 1u << uint(site % 32));",
             "}"]
    for sampler, coord, result in _OVERLOADS:
        lines += [f"{result} psmlab_fetch(int site, {sampler} s, {coord} p, int lod) {{",
                  "    bool bad_lod = lod < 0 || lod >= textureQueryLevels(s);",
                  f"    psmlab_mark(site, bad_lod || any(lessThan(p, {coord}(0))) "
                  f"|| any(greaterThanEqual(p, textureSize(s, bad_lod ? 0 : lod))));",
                  "    return texelFetch(s, p, lod);", "}"]
    return "\n".join(lines) + "\n"


@pytest.fixture
def fetch_check(ctx, monkeypatch):
    """Programs built from here on check their texelFetches; ``fetch_check.outside()`` lists the
    file:line of every site that fetched outside since the last call."""
    expand = programs.ShaderLibrary.expand
    sites: list[str] = []  # site number -> shaders/FILE:LINE
    flags = ctx.buffer(reserve=MAX_SITES // 8)
    flags.write(bytes(MAX_SITES // 8))

    def checked_expand(library, rel, defines=None, includes=None):
        src = expand(library, rel, defines, includes)
        if not _FETCH.search(src.text):
            return src
        lines = src.text.split("\n")
        out = []
        for n, line in enumerate(lines):
            def site(_, n=n):
                sites.append(src.locate(n + 1))
                assert len(sites) < MAX_SITES
                return f"psmlab_fetch({len(sites) - 1}, "
            out.append(line if n == 0 else _FETCH.sub(site, line))
        added = _checked_fetches()
        text = out[0] + "\n" + added + "\n".join(out[1:])
        origin = src.origin[:1] + [("<fetch check>", 0)] * added.count("\n") + src.origin[1:]
        return programs.Source(text, origin, src.files)

    class Check:
        def bind(self):
            flags.bind_to_storage_buffer(CHECK_BINDING)

        def outside(self) -> list[str]:
            ctx.memory_barrier(moderngl.BUFFER_UPDATE_BARRIER_BIT)
            bits = np.unpackbits(np.frombuffer(flags.read(), np.uint8), bitorder="little")
            flags.write(bytes(MAX_SITES // 8))
            return sorted({sites[i] for i in np.nonzero(bits)[0]})

        @property
        def sites(self) -> int:
            return len(sites)

    monkeypatch.setattr(programs.ShaderLibrary, "expand", checked_expand)
    check = Check()
    check.bind()
    yield check
    flags.release()


def test_the_check_catches_a_fetch_past_the_edge(ctx, fetch_check, tmp_path):
    library = programs.ShaderLibrary(ctx, root=tmp_path)
    tex = ctx.texture((4, 4), 1, np.arange(16, dtype=np.float32).tobytes(), dtype="f4")
    out = ctx.buffer(reserve=16 * 4)
    found = {}
    for name, coord in (("past", "ivec2(gl_LocalInvocationID.xy) + ivec2(1, 0)"),
                        ("clamped", "min(ivec2(gl_LocalInvocationID.xy) + ivec2(1, 0), ivec2(3))")):
        path = f"fetch_{name}.comp"
        (tmp_path / path).write_text(
            "layout(local_size_x = 4, local_size_y = 4) in;\nuniform sampler2D u_tex;\n"
            "layout(std430, binding = 1) writeonly buffer Out { float o[]; };\n"
            f"void main() {{ o[gl_LocalInvocationIndex] = texelFetch(u_tex, {coord}, 0).r; }}\n")
        handle = library.compute(path)
        tex.use(0)
        handle.program["u_tex"] = 0
        out.bind_to_storage_buffer(1)
        fetch_check.bind()
        handle.program.run(1, 1)
        found[name] = fetch_check.outside()
    library.release()
    tex.release()
    out.release()
    assert found["past"] == ["shaders/fetch_past.comp:4"]
    assert found["clamped"] == []


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_no_texel_fetch_outside_its_texture(ctx, default_scene, fetch_check, variant):
    before = fetch_check.sites
    frame_bytes(ctx, default_scene, variant)
    assert fetch_check.sites > before or variant == "psm off"  # fetches were checked
    assert fetch_check.outside() == []
