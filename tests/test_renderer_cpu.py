"""The CPU side of a frame (issue 6): what the renderer skips or reuses between frames must
never change what it draws."""
import dataclasses

import numpy as np
import pytest

from app.gpu.timers import GpuTimers
from app.particles.sort import reference_order as back_to_front
from conftest import small_settings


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
