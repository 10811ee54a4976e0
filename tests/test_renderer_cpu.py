"""The CPU side of a frame (issue 6): what the renderer skips or reuses between frames must
never change what it draws."""
import dataclasses

import numpy as np
import pytest
from moderngl import Uniform

from app.gpu.programs import ShaderLibrary
from app.gpu.timers import GpuTimers
from app.gpu.uniforms import write_uniform
from app.passes.particles import back_to_front
from app.shadows.psm.binding import PsmBinding as ParticleShadowBinding
from conftest import small_settings


COMPOSITE_INCLUDES = ParticleShadowBinding.includes.fget(ParticleShadowBinding)


@pytest.fixture
def composite_program(ctx):
    lib = ShaderLibrary(ctx)
    yield lib, lib.program("common/fullscreen.vert", "scene/composite.frag", includes=COMPOSITE_INCLUDES).program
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
    handle = lib.program("common/fullscreen.vert", "scene/composite.frag", includes=COMPOSITE_INCLUDES)
    assert handle.try_rebuild() and handle.program is not p  # what hot reload does
    write_uniform(handle.program, "u_ambient", 0.25)
    assert sent == ["u_ambient", "u_ambient"] and handle.program["u_ambient"].value == 0.25


def test_back_to_front_is_a_stable_sort_of_16_bit_depth():
    rng = np.random.default_rng(2)
    view = np.eye(4, dtype=np.float32)
    view[:3, 2] = np.float32([0.3, -0.5, 0.81])
    for n in (0, 1, 5, 70_000):
        pos = rng.normal(size=(n, 3)).astype(np.float32)
        if n:
            pos[: n // 3] = pos[0]  # ties: kept in index order
        order = back_to_front(np.ascontiguousarray(pos.T), view)
        assert order.dtype == np.uint32 and len(order) == n
        if n:
            z = pos[:, 0] * view[0, 2] + pos[:, 1] * view[1, 2] + pos[:, 2] * view[2, 2]
            lo, hi = float(z.min()), float(z.max())
            key = ((z - lo) * (65535.0 / (hi - lo) if hi > lo else 0.0)).astype(np.uint16)
            assert np.array_equal(order, np.argsort(key, kind="stable"))


def test_frames_that_reuse_buffers_and_caches_draw_what_a_fresh_renderer_draws(ctx, default_scene):
    from app.renderer import Renderer

    s = small_settings(default_scene)
    r = Renderer(ctx, default_scene, s)
    try:
        first = r.render(0.5)
        records = first.particles.gpu_records()
        r.render(1.0)
        r.camera.yaw_deg += 20.0  # the camera state is remade
        r.camera.target += 0.25  # in place, as the window pans
        r.settings.update({"particles.count": 3000})  # the particles are remade
        r.settings.update({"psm.mode": "external"})
        frame = r.render(2.0)
        assert frame.particles.count == 3000 and frame.particles.gpu_records() is not records
        again = r.render(2.0)
        assert again.particles.gpu_records() is frame.particles.gpu_records()  # rewritten, not reallocated
        image = r.read_color()
        camera = r.camera
    finally:
        r.release()
    fresh = Renderer(ctx, default_scene, r.settings)
    try:
        fresh.camera = dataclasses.replace(camera, target=camera.target.copy())  # nothing cached
        fresh.render(2.0)
        assert np.array_equal(fresh.read_color(), image)
    finally:
        fresh.release()


def test_timer_scope_left_by_an_exception_is_closed_and_unread(ctx):
    t = GpuTimers(ctx)
    t.begin_frame()
    with pytest.raises(ValueError):
        with t.scope("a"):
            raise ValueError("in the block")
    assert t._open is None and t._rings["a"].pending == [None] * len(t._rings["a"].pending)
    with t.scope("a"):
        pass
    t.end_frame()
    ctx.finish()
    t.drain()
    assert t.stats["a"].results_read == 1
    off = GpuTimers(ctx, enabled=False)
    with off.scope("a"), off.scope("b"):  # disabled: nothing is timed, nothing can nest wrongly
        pass
    t.release()
