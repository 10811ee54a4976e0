"""The GPU interface from one source (app/gpu/interface.py): std140 blocks as the driver lays
them out, constants as the shader sees them, generated includes in error messages."""
import numpy as np
import pytest

from app.errors import ShaderError
from app.gpu.interface import BlockBuffer, GlslConstants, UniformBlock, generated_source
from app.gpu.programs import ShaderLibrary

# Every std140 case the project uses: scalars after vectors, a vec3 followed by a float (packs
# into the vec3's last word), arrays (16-byte stride), a mat4 (four columns).
FIELDS = (("u_f", "float"), ("u_v2", "vec2"), ("u_v3", "vec3"), ("u_after_v3", "float"),
          ("u_i", "int"), ("u_iv2", "ivec2"), ("u_m", "mat4"), ("u_cells", "ivec4[2]"),
          ("u_floats", "float[3]"), ("u_v4", "vec4"))
# The std140 offsets, worked out by hand from the rules (GL 4.5 spec, 7.6.2.2).
EXPECTED_OFFSETS = {"u_f": 0, "u_v2": 8, "u_v3": 16, "u_after_v3": 28, "u_i": 32, "u_iv2": 40, "u_m": 48,
                    "u_cells": 112, "u_floats": 144, "u_v4": 192}
BLOCK = UniformBlock("test/interface_block.glsl", "TestBlock", binding=9, fields=FIELDS)
CONSTANTS = GlslConstants("test/interface_constants.glsl", {"T_GROUP": 4, "T_SCALE": 0.5, "T_FLAG": True,
                                                             "T_NEGATIVE": -3})


def test_offsets_follow_std140():
    assert {k: v[0] for k, v in BLOCK.layout.items()} == EXPECTED_OFFSETS
    assert BLOCK.size == 208


def _values():
    m = np.arange(16, dtype=np.float32).reshape(4, 4) + 100
    return {"u_f": 1.5, "u_v2": (2.0, 3.0), "u_v3": (4.0, 5.0, 6.0), "u_after_v3": 7.0, "u_i": -8,
            "u_iv2": (9, 10), "u_m": m, "u_cells": [(11, 12, 13, 14), (15, 16, 17, 18)],
            "u_floats": (19.0, 20.0, 21.0), "u_v4": (22.0, 23.0, 24.0, 25.0)}


SHADER = """
#include "gen/test/interface_constants.glsl"
#include "gen/test/interface_block.glsl"
layout(local_size_x = T_GROUP) in;
layout(std430, binding = 0) buffer Out { float v[]; };
void main() {
    if (gl_LocalInvocationIndex != 0u) return;
    v[0] = u_f; v[1] = u_v2.x; v[2] = u_v2.y; v[3] = u_v3.x; v[4] = u_v3.y; v[5] = u_v3.z;
    v[6] = u_after_v3; v[7] = float(u_i); v[8] = float(u_iv2.x); v[9] = float(u_iv2.y);
    for (int c = 0; c < 4; c++) for (int r = 0; r < 4; r++) v[10 + 4 * c + r] = u_m[c][r];
    for (int k = 0; k < 2; k++) for (int j = 0; j < 4; j++) v[26 + 4 * k + j] = float(u_cells[k][j]);
    for (int k = 0; k < 3; k++) v[34 + k] = u_floats[k];
    for (int j = 0; j < 4; j++) v[37 + j] = u_v4[j];
    v[41] = float(gl_WorkGroupSize.x); v[42] = T_SCALE; v[43] = float(T_FLAG); v[44] = float(T_NEGATIVE);
}
"""


def test_the_shader_reads_back_every_field(ctx, tmp_path):
    (tmp_path / "t").mkdir()
    (tmp_path / "t/read.comp").write_text(SHADER)
    lib = ShaderLibrary(ctx, tmp_path)
    program = lib.compute("t/read.comp").program
    block = BlockBuffer(ctx, BLOCK)
    out = ctx.buffer(reserve=4 * 45)
    try:
        values = _values()
        block.write(values)
        block.bind()
        out.bind_to_storage_buffer(0)
        program.run(1)
        got = np.frombuffer(out.read(), np.float32)
    finally:
        block.release()
        out.release()
        lib.release()
    m = values["u_m"]
    # GLSL's u_m[c][r] is column c: the c-th group of four floats in memory (row c of the
    # row-vector-layout numpy matrix).
    expected = [1.5, 2, 3, 4, 5, 6, 7, -8, 9, 10, *m.reshape(-1), *range(11, 19), 19, 20, 21, 22, 23, 24, 25,
                4, 0.5, 1, -3]
    np.testing.assert_array_equal(got, np.asarray(expected, np.float32))


def test_block_buffer_writes_only_changed_bytes(ctx, monkeypatch):
    block = BlockBuffer(ctx, BLOCK)
    writes = []
    real = type(block.buffer).write
    monkeypatch.setattr(type(block.buffer), "write", lambda self, data, offset=0: (writes.append(1), real(self, data, offset)))
    try:
        values = _values()
        block.write(values)
        block.write(dict(values))
        assert len(writes) == 1
        block.write({**values, "u_f": 2.5})
        assert len(writes) == 2
    finally:
        block.release()


def test_pack_refuses_missing_and_unknown_fields():
    values = _values()
    del values["u_f"]
    with pytest.raises(KeyError, match="missing \\['u_f'\\]"):
        BLOCK.pack(values)
    with pytest.raises(KeyError, match="unknown \\['u_nope'\\]"):
        BLOCK.pack({**_values(), "u_nope": 1})


def test_declarations_are_checked():
    with pytest.raises(ValueError, match="unsupported type"):
        UniformBlock("test/bad.glsl", "Bad", 0, (("u_x", "dmat3"),))
    with pytest.raises(ValueError, match="UPPER_CASE"):
        GlslConstants("test/bad_constants.glsl", {"lower": 1})
    with pytest.raises(ShaderError, match="declared twice"):
        GlslConstants("test/interface_constants.glsl", {"T_GROUP": 5})
    assert generated_source("gen/test/interface_constants.glsl").count("#define") == 4
    assert generated_source("test/interface_constants.glsl") is None  # only gen/ paths are generated


def test_an_undeclared_generated_include_names_itself(ctx, tmp_path):
    (tmp_path / "t").mkdir()
    (tmp_path / "t/bad.comp").write_text('#include "gen/test/nothing.glsl"\nlayout(local_size_x = 1) in;\nvoid main() {}\n')
    with pytest.raises(ShaderError, match="gen/test/nothing.glsl is not declared"):
        ShaderLibrary(ctx, tmp_path).compute("t/bad.comp")


def test_errors_in_generated_lines_name_the_generated_file(ctx, tmp_path):
    GlslConstants("test/broken_constants.glsl", {"T_BROKEN": 1})
    (tmp_path / "t").mkdir()
    # T_BROKEN is an int: assigning it to a vec2 fails on the line that uses it, in the user's file.
    (tmp_path / "t/use.comp").write_text('#include "gen/test/broken_constants.glsl"\nlayout(local_size_x = 1) in;\n'
                                         "void main() {\n    vec2 v = T_BROKEN;\n}\n")
    with pytest.raises(ShaderError) as info:
        ShaderLibrary(ctx, tmp_path).compute("t/use.comp")
    assert "shaders/t/use.comp:4" in str(info.value)


def test_includes_rename_an_include_for_one_program(ctx, tmp_path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib/one.glsl").write_text("float value() { return 1.0; }\n")
    (tmp_path / "lib/two.glsl").write_text("float value() { return 2.0; }\n")
    (tmp_path / "t").mkdir()
    (tmp_path / "t/main.comp").write_text('#include "lib/entry.glsl"\nlayout(local_size_x = 1) in;\n'
                                          "layout(std430, binding = 0) buffer B { float v[]; };\n"
                                          "void main() { v[0] = value(); }\n")
    lib = ShaderLibrary(ctx, tmp_path)
    out = ctx.buffer(reserve=4)
    got = []
    try:
        for target in ("lib/one.glsl", "lib/two.glsl"):
            h = lib.compute("t/main.comp", includes={"lib/entry.glsl": target})
            out.bind_to_storage_buffer(0)
            h.program.run(1)
            got.append(float(np.frombuffer(out.read(), np.float32)[0]))
    finally:
        out.release()
        lib.release()
    assert got == [1.0, 2.0]


def test_no_two_uniform_blocks_of_the_app_share_a_binding_point():
    """Every UniformBlock declared in app/ (each module's globals, every module imported) has a
    binding point of its own: two blocks at one point would read each other's bytes in a pass
    that binds both."""
    import importlib
    import pkgutil

    import app

    blocks = {}
    for info in pkgutil.walk_packages(app.__path__, "app."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for value in vars(module).values():
            if isinstance(value, UniformBlock):
                blocks[value.name] = value
    by_point = {}
    for block in blocks.values():
        by_point.setdefault(block.binding, []).append(block.name)
    assert len(blocks) >= 10, sorted(blocks)  # the scan found the app's blocks
    assert all(len(names) == 1 for names in by_point.values()), {p: n for p, n in by_point.items() if len(n) > 1}
