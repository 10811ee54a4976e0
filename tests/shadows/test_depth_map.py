"""The depth-function maps shared by psm.mode=fom and moments (app/shadows/depth_map.py): target
layout, refusals, the full renderer with each, and their debug views."""
import numpy as np
import pytest

from app.errors import GpuError
from app.shadows.depth_map import map_bytes, target_components
from app.ui.debug_views import DebugView, view_spec

from conftest import small_settings
from shadow_frames import PsmRunner, cloud, park_framebuffer, shaders  # noqa: F401 (fixtures)


def test_target_layout_and_bytes():
    assert target_components(5) == [4, 1] and target_components(17) == [4, 4, 4, 4, 1]
    assert target_components(7) == [4, 4]  # RGB float is not colour-renderable: 3 -> 4
    assert map_bytes(64, 5, "f4") == 64 * 64 * 5 * 4 and map_bytes(64, 5, "f2") == 64 * 64 * 5 * 2


@pytest.mark.parametrize("mode,key", [("fom", "fom.resolution"), ("moments", "moments.resolution")])
def test_over_the_memory_budget_is_refused_by_name(ctx, shaders, mode, key):
    runner = PsmRunner(ctx, shaders)
    try:
        with pytest.raises(GpuError, match=rf"psm.mode={mode} at {key}=1024 .* over psm.memory_budget_mb=1"):
            runner.run(cloud(10), **{"psm__mode": mode, key.replace(".", "__"): 1024, "psm__memory_budget_mb": 1})
    finally:
        runner.release()


@pytest.mark.parametrize("mode", ["fom", "moments"])
def test_full_frame_shadows_the_ground_and_self_shadows_the_particles(ctx, make_renderer, default_scene, mode):
    """The whole pipeline (debug mode: declared writes and GL errors checked) with the technique:
    the image differs from psm.mode=off where particles and their shadow are, and is never
    lighter; the technique's debug view draws its map."""
    s = small_settings(default_scene, **{"ssao.enabled": False, "fom.resolution": 64, "moments.resolution": 64})
    images = {}
    for m in ("off", mode):
        sm = s.copy()
        sm["psm.mode"] = m
        r = make_renderer(default_scene, sm)
        frame = r.render()
        images[m] = r.read_color()[..., :3].astype(np.int32)
    darker = (images["off"] - images[mode]).max(axis=2)
    assert (darker > 8).mean() > 0.02 and (images[mode] <= images["off"] + 1).all()
    assert frame.stats["psm.memory_bytes"] == r.pass_named("psm").technique.memory_bytes() > 0
    view = DebugView(ctx, r.shaders, view_spec("fom.coefficients" if mode == "fom" else "moments.moments"))
    try:
        tex = view.render(frame)
        assert tex is not None, view.status
        img = np.frombuffer(tex.read(), np.uint8)
        assert img.std() > 0  # a map with structure, not a flat fill
    finally:
        view.release()
    assert ctx.error == "GL_NO_ERROR"
