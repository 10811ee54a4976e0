"""write_uniform (app/gpu/uniforms.py): only changed bytes reach the driver, and a rebuilt
program gets every uniform again."""
import numpy as np
import pytest
from moderngl import Uniform

from app import SHADER_DIR
from app.gpu.programs import ShaderLibrary
from app.gpu.uniforms import write_uniform


# A float, a vec3 and a mat4, all read by the shader so the driver keeps them.
FRAGMENT = """uniform float u_ambient;
uniform vec3 u_light_color;
uniform mat4 u_shadow_matrix;
out vec4 c;
void main() { c = u_shadow_matrix * vec4(u_light_color, u_ambient); }
"""


@pytest.fixture
def composite_program(ctx, tmp_path):
    (tmp_path / "t").mkdir()
    (tmp_path / "t/loose.frag").write_text(FRAGMENT)
    (tmp_path / "t/fullscreen.vert").write_text((SHADER_DIR / "common/fullscreen.vert").read_text())
    lib = ShaderLibrary(ctx, tmp_path)
    yield lib, lib.program("t/fullscreen.vert", "t/loose.frag").program
    lib.release()


@pytest.fixture
def sent(monkeypatch):
    """Names of the uniforms whose bytes went to the driver."""
    names = []
    write = Uniform.write

    def recording(self, data):
        names.append(self.name)
        write(self, data)

    monkeypatch.setattr(Uniform, "write", recording)
    return names


def test_write_uniform_sends_only_changed_bytes(ctx, composite_program, sent):
    _, p = composite_program
    write_uniform(p, "u_ambient", 0.25)
    write_uniform(p, "u_ambient", 0.25)
    assert sent == ["u_ambient"] and p["u_ambient"].value == 0.25
    write_uniform(p, "u_ambient", 0.5)
    write_uniform(p, "u_ambient", -0.0)
    write_uniform(p, "u_ambient", 0.0)  # equal to -0.0 as a number, not as bytes
    assert sent == ["u_ambient"] * 4 and p["u_ambient"].value == 0.0
    m = np.arange(16, dtype=np.float64).reshape(4, 4)
    write_uniform(p, "u_shadow_matrix", m)
    write_uniform(p, "u_shadow_matrix", m.astype(np.float32))  # the same float32 bytes
    m[0, 0] = 7.0  # changed in place: still noticed, bytes are compared
    write_uniform(p, "u_shadow_matrix", m)
    assert sent[4:] == ["u_shadow_matrix"] * 2
    assert np.array_equal(np.frombuffer(p["u_shadow_matrix"].read(), np.float32).reshape(4, 4), m)
    write_uniform(p, "u_light_color", (1.0, 2.0, 3.0))
    write_uniform(p, "u_light_color", (1, 2, 3))  # packs to the same bytes
    assert sent[6:] == ["u_light_color"] and p["u_light_color"].value == (1.0, 2.0, 3.0)
    write_uniform(p, "u_not_in_the_program", 1)  # stripped or absent: nothing to do
    assert len(sent) == 7


def test_a_rebuilt_program_gets_every_uniform_again(ctx, composite_program, sent):
    lib, p = composite_program
    write_uniform(p, "u_ambient", 0.25)
    handle = lib.program("t/fullscreen.vert", "t/loose.frag")
    assert handle.try_rebuild() and handle.program is not p  # what hot reload does
    write_uniform(handle.program, "u_ambient", 0.25)
    assert sent == ["u_ambient", "u_ambient"] and handle.program["u_ambient"].value == 0.25
