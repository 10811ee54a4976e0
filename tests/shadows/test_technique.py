"""The particle-shadow interface (app/shadows/technique.py): the registry, the memory each
technique reports, the off technique, and a technique added by a test alone."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.settings import lookup
from app.shadows import technique as interface
from app.shadows.passes import ParticleShadowPass
from app.shadows.sampling import sample_points
from app.shadows.technique import ParticleShadowBinding, ParticleShadowTechnique, technique_class, techniques
from app.ui.debug_views import view_spec
from conftest import IMAGES, small_settings
from depth_map_model import BuildMemory
from shadow_frames import PsmRunner, cloud, park_framebuffer, shaders  # noqa: F401 (fixtures)

FAKE_GLSL = Path(__file__).parent / "fake_technique.glsl"
FAKE_T = 0.375  # what fake_technique.glsl returns everywhere


def test_the_registry_serves_every_psm_mode_choice():
    found = techniques()
    assert set(found) == set(lookup("psm.mode").choices)
    for mode, cls in found.items():
        assert cls.mode == mode and issubclass(cls, ParticleShadowTechnique)
        for name in cls.debug_views:  # each shows one of its resources, or its binding at the receivers
            spec = view_spec(name)
            assert spec.resource in cls.writes or spec.particle_shadow, (mode, name)
        for key in cls.settings_keys:
            assert lookup(key).key == key and key.split(".")[0] == cls.settings_group, (mode, key)
        assert set(cls.writes) <= set(ParticleShadowPass.writes), mode
    # What the pass declares it may write: the binding and every technique's resources.
    assert ParticleShadowPass.writes == ("particle_shadow", "psm.volume", "psm.texture", "psm.local",
                                         "psm.coverage_mask", "psm.translucency", "fom.map", "moments.map")
    with pytest.raises(KeyError, match="psm.mode='nope'"):
        technique_class("nope")


@pytest.mark.parametrize("mode, overrides", [
    ("psm", {"psm__voxelize": "raster", "psm__coverage": True, "psm__keep_local": True}),
    ("psm", {"psm__voxelize": "raster", "psm__coverage": False, "psm__format": "optical_depth"}),
    ("psm", {"psm__voxelize": "compute", "psm__coverage": True, "psm__keep_local": True, "psm__depth": 128}),
    ("psm", {"psm__voxelize": "compute", "psm__coverage": False, "psm__resolution": 128}),
    ("psm", {"psm__voxelize": "binned"}),
    ("external", {"psm__resolution": 128}),
    ("fom", {"fom__coefficients": 3, "fom__resolution": 32}),  # 7 channels: 4 + 4 components
    ("fom", {"fom__coefficients": 8, "fom__resolution": 64}),  # 17: 4 + 4 + 4 + 4 + 1
    ("fom", {"fom__coefficients": 2, "fom__resolution": 32, "psm__map_accumulate": "binned"}),
    ("moments", {"moments__count": 4, "moments__precision": "float32", "moments__resolution": 32}),
    ("moments", {"moments__count": 4, "moments__precision": "float16", "moments__resolution": 32}),
    ("moments", {"moments__count": 8, "moments__precision": "float16", "moments__resolution": 64,
                 "moments__basis": "trigonometric"}),
    ("moments", {"moments__count": 8, "moments__precision": "float32", "moments__resolution": 32,
                 "psm__map_accumulate": "binned"}),
    ("moments", {"moments__count": 4, "moments__precision": "float16", "moments__resolution": 32,
                 "psm__map_accumulate": "binned"}),
    ("off", {}),
])
def test_memory_report_counts_what_the_technique_allocated(ctx, shaders, monkeypatch, mode, overrides):
    """memory_bytes() is what the technique's GL objects hold, counted twice, independently of its
    own arithmetic: from the sizes, components and dtypes of the moderngl objects its builds made,
    and from the GL driver's answers about the objects alive that its builds made. Its parameter
    blocks (a few dozen bytes, made with the technique) are not part of the report. A second build
    of the same frame holds the same (the map and bins are kept)."""
    runner = PsmRunner(ctx, shaders)
    frame = runner.frame(cloud(300), psm__mode=mode, **overrides)
    cls = technique_class(mode)
    tech = cls(ctx, shaders)
    memory = BuildMemory(ctx, cls, monkeypatch)
    try:
        for _ in range(2):
            if tech.needed(frame):
                tech.build(frame)
            assert ctx.error == "GL_NO_ERROR"
            assert (tech.memory_bytes(),) * 2 == memory.bytes()
        assert memory.builds == (0 if mode == "off" else 2)
        assert (memory.bytes()[0] > 0) == (mode != "off")
    finally:
        tech.release()
        runner.release()


def test_off_renders_the_composite_of_psm_mode_off_before_the_interface(make_renderer, default_scene):
    """tests/images/psm_off_192x108.png: the default scene at these settings, psm.mode=off,
    rendered by commit bac0e88 (one sampling shader with a runtime mode and dummy textures),
    regenerated from this test's settings when the particles' closed form moved every particle
    (issue 12: a hash that numpy and GLSL share instead of numpy's RNG; branch gpu-sim), and
    again when the opaque shadow map was fitted to the emitters' analytic bound instead of the
    particles' extremes of the frame (issue 12: no per-particle CPU work; 184 pixels along the
    boxes' shadow edges moved, by up to 12 8-bit steps, as the shadow map's texels shifted).

    One change since is meant to show: bac0e88's particles wrote depth (its
    ``ctx.depth_mask = False`` set nothing: moderngl keeps the mask on the framebuffer), so a
    disc drawn later lost its pixels behind an intersecting one drawn before it. Now they do not
    write depth. On this image that moves 8 pixels by one 8-bit step; every other pixel is equal.
    The SSAO is the one the image was made with (the defaults before issue 35 changed them)."""
    from PIL import Image

    image_ssao = {"ssao.radius_px": 128.0, "ssao.intensity": 1.0, "ssao.blur": False}
    r = make_renderer(default_scene, small_settings(default_scene, **{"psm.mode": "off", **image_ssao}))
    frame = r.render()
    want = np.asarray(Image.open(IMAGES / "psm_off_192x108.png").convert("RGB"))
    diff = np.abs(r.read_color()[..., :3].astype(int) - want.astype(int)).max(axis=2)
    assert diff.max() <= 1 and np.count_nonzero(diff) <= 8
    assert frame["particle_shadow"].technique == "off" and frame["particle_shadow"].bind(None, 5) == 0
    assert "psm" not in frame.stats["passes_run"]  # no GPU work


class _FakeBinding(ParticleShadowBinding):
    technique = "fake"
    glsl = str(FAKE_GLSL)  # an absolute path: ShaderLibrary reads it as it is

    def bind(self, program, first_unit: int) -> int:
        return 0


class _FakeTechnique(ParticleShadowTechnique):
    mode = "fake"
    writes = ("fake.built",)

    def build(self, frame):
        frame["fake.built"] = frame.index
        return _FakeBinding()

    def memory_bytes(self) -> int:
        return 0


def test_a_fourth_technique_plugs_in_from_a_test(make_renderer, default_scene, monkeypatch):
    monkeypatch.setitem(interface._REGISTRY, "fake", _FakeTechnique)
    assert "fake.built" in ParticleShadowPass.writes  # the pass declares it without an edit
    s = small_settings(default_scene)
    s._values["psm.mode"] = "fake"  # not among the psm.mode choices of app/settings.py: set past the check
    r = make_renderer(default_scene, s)  # debug: an undeclared write would fail
    frame = r.render()
    assert frame["fake.built"] == 0 and frame["particle_shadow"].technique == "fake"
    assert "psm" in frame.stats["passes_run"]
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 3.0, -2.0], [5.0, 50.0, 5.0]])
    assert np.array_equal(sample_points(r, pts), np.full(3, FAKE_T))
    # The receivers, at T = 0.375 everywhere, are darker than without particle shadows.
    fake_image = r.read_color()[..., :3].astype(np.int32)
    off = make_renderer(default_scene, small_settings(default_scene, **{"psm.mode": "off"}))
    off.render()
    assert (fake_image <= off.read_color()[..., :3]).all() and (fake_image < off.read_color()[..., :3]).any()
