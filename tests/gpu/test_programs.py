"""Shader library: includes, defines, errors as file:line through includes, hot reload."""
import os
import time

import pytest

from app.errors import ShaderError
from app.gpu.programs import ShaderLibrary


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    # Hot reload compares mtimes; make each write visibly newer.
    t = time.time() + _write.bump
    _write.bump += 1
    os.utime(path, (t, t))


_write.bump = 1


@pytest.fixture
def tree(tmp_path):
    _write(tmp_path / "common/lib.glsl", "float twice(float x) {\n    return 2.0 * x;\n}\n")
    _write(tmp_path / "t/main.comp", 'layout(local_size_x = 1) in;\n#include "common/lib.glsl"\n'
           "layout(std430, binding = 0) buffer B { float v[]; };\n"
           "void main() { v[0] = twice(float(SCALE)); }\n")
    return tmp_path


def test_include_and_define(ctx, tree):
    lib = ShaderLibrary(ctx, tree)
    h = lib.compute("t/main.comp", {"SCALE": 21})
    buf = ctx.buffer(reserve=4)
    buf.bind_to_storage_buffer(0)
    h.program.run(1)
    import numpy as np

    assert np.frombuffer(buf.read(), np.float32)[0] == 42.0
    assert {p.name for p in h.files} == {"lib.glsl", "main.comp"}
    buf.release()
    lib.release()


def test_error_is_mapped_to_the_included_file_and_line(ctx, tree):
    _write(tree / "common/lib.glsl", "float twice(float x) {\n    return 2.0 * undefined_name;\n}\n")
    lib = ShaderLibrary(ctx, tree)
    with pytest.raises(ShaderError) as e:
        lib.compute("t/main.comp", {"SCALE": 1})
    assert "shaders/common/lib.glsl:2" in str(e.value)
    lib.release()


def test_hot_reload_keeps_last_good_program(ctx, tree):
    lib = ShaderLibrary(ctx, tree)
    h = lib.compute("t/main.comp", {"SCALE": 1})
    good = h.program
    _write(tree / "common/lib.glsl", "float twice(float x) { return oops; }\n")
    assert lib.reload_changed() == [h]
    assert h.program is good and "shaders/common/lib.glsl:1" in h.error
    _write(tree / "common/lib.glsl", "float twice(float x) { return 3.0 * x; }\n")
    lib.reload_changed()
    assert h.error is None and h.program is not good and h.generation == 1
    lib.release()


def test_missing_include_names_the_file(ctx, tree):
    _write(tree / "t/bad.comp", 'layout(local_size_x = 1) in;\n#include "common/nope.glsl"\nvoid main() {}\n')
    lib = ShaderLibrary(ctx, tree)
    with pytest.raises(ShaderError, match=r"shaders/common/nope\.glsl.*included from bad\.comp"):
        lib.compute("t/bad.comp")
    lib.release()


def test_a_shader_that_is_not_utf8_names_the_file(ctx, tree):
    """A Latin-1 comment (an editor's encoding) raised UnicodeDecodeError out of the library."""
    (tree / "common/lib.glsl").write_bytes("// caf\xe9\nfloat twice(float x) { return 2.0 * x; }\n".encode("latin-1"))
    lib = ShaderLibrary(ctx, tree)
    with pytest.raises(ShaderError) as e:
        lib.compute("t/main.comp", {"SCALE": 1})
    assert str(e.value) == ("shaders/common/lib.glsl: cannot read shader (included from main.comp): "
                            "not UTF-8 text (invalid continuation byte at byte 6)")
    lib.release()


def test_hot_reload_of_a_file_that_is_not_utf8_keeps_the_last_good_program(ctx, tree):
    lib = ShaderLibrary(ctx, tree)
    h = lib.compute("t/main.comp", {"SCALE": 1})
    good = h.program
    (tree / "common/lib.glsl").write_bytes(b"\xff\xfe float twice(float x) { return x; }\n")
    assert lib.reload_changed() == [h]
    assert h.program is good and "shaders/common/lib.glsl" in h.error and "not UTF-8" in h.error
    lib.release()


def test_every_shipped_shader_is_used_by_a_pass_or_test():
    """A shader file nobody loads is dead code; a newcomer should trust what is in shaders/."""
    from app import SHADER_DIR, ROOT

    code = "".join(p.read_text() for d in ("app", "tests") for p in (ROOT / d).rglob("*.py"))
    code += "".join(p.read_text() for p in SHADER_DIR.rglob("*") if p.is_file())
    for f in SHADER_DIR.rglob("*"):
        if f.is_file():
            rel = f.relative_to(SHADER_DIR).as_posix()
            assert rel in code, f"shaders/{rel} is not used anywhere"
