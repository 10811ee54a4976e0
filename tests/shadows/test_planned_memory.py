"""Every particle-shadow technique knows its GPU memory before it allocates anything
(``planned_memory_bytes``, app/shadows/technique.py): after a real frame it holds exactly that
(frame.stats['psm.memory_bytes']), for each technique, variant and accumulation path, with the
binned paths' bins sized from the particle count. The compare mode checks its budget with it."""
from __future__ import annotations

import pytest

from conftest import small_settings
from app.shadows.depth_map import map_bytes
from app.shadows.technique import technique_class
from depth_map_model import BuildMemory

CASES = {
    "off": {},
    "external": {"psm.resolution": 64},
    "psm raster": {"psm.voxelize": "raster"},
    "psm compute": {"psm.voxelize": "compute"},
    "psm binned": {"psm.voxelize": "binned"},
    "fom 3 raster": {"fom.coefficients": 3, "fom.resolution": 32},
    "fom 8 binned": {"fom.coefficients": 8, "fom.resolution": 32, "psm.map_accumulate": "binned"},
    "moments 4 float16": {"moments.count": 4, "moments.precision": "float16", "moments.resolution": 32},
    "moments 8 float32 binned": {"moments.count": 8, "moments.precision": "float32", "moments.resolution": 32,
                                 "psm.map_accumulate": "binned"},
}


@pytest.mark.parametrize("count", (1, 5000))
@pytest.mark.parametrize("case", CASES)
def test_planned_memory_is_what_a_frame_holds(ctx, make_renderer, default_scene, monkeypatch, case, count):
    """The plan, the report and what the frame's build really made and holds (counted from the
    GL objects, moderngl's and the driver's: tests/depth_map_model.py's BuildMemory) agree."""
    mode = case.split()[0]
    s = small_settings(default_scene, **{"psm.mode": mode, "particles.count": count, "render.size": (40, 24),
                                         "ssao.enabled": False, **CASES[case]})
    planned = technique_class(mode).planned_memory_bytes(s, count)
    held = BuildMemory(ctx, technique_class(mode), monkeypatch)
    frame = make_renderer(default_scene, s).render()
    assert ctx.error == "GL_NO_ERROR"
    if mode == "off":  # no pass runs, nothing is held
        assert "psm.memory_bytes" not in frame.stats and planned == 0 and held.builds == 0
    else:
        assert held.builds == 1
        assert (frame.stats["psm.memory_bytes"],) * 2 == held.bytes() and held.bytes()[0] == planned


@pytest.mark.parametrize("mode, settings, texels, values, size", [
    ("external", {"psm.resolution": 64}, 64 * 64, 1, 1),
    ("fom", {"fom.coefficients": 3, "fom.resolution": 32}, 32 * 32, 8, 4),  # 7 values: 4 + 4 components
    ("moments", {"moments.count": 4, "moments.precision": "float16", "moments.resolution": 32}, 32 * 32, 5, 2),  # 5: 4 + 1
])
def test_planned_map_bytes_by_hand(default_scene, mode, settings, texels, values, size):
    """The raster paths' maps in closed form: texels x stored components x bytes a component."""
    s = small_settings(default_scene, **{"psm.mode": mode, **settings})
    assert technique_class(mode).planned_memory_bytes(s, 100) == texels * values * size


def test_binned_maps_plan_their_bins(default_scene):
    """psm.map_accumulate=binned adds bins that grow with the count, beyond the map itself."""
    s = small_settings(default_scene, **{"psm.mode": "fom", "fom.coefficients": 3, "fom.resolution": 32,
                                         "psm.map_accumulate": "binned"})
    plan = technique_class("fom").planned_memory_bytes
    base = map_bytes(32, 7, "f4")
    assert base < plan(s, 1) < plan(s, 100_000)
    assert plan(s, 100_000) - base >= 4 * 100_000  # at least one 4-byte entry a particle
