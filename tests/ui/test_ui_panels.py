"""The settings panel and the schema round trip, headless: every key has a widget, every value
a widget can write is valid, and Dear ImGui draws the whole panel without a window."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

imgui_bundle = pytest.importorskip("imgui_bundle")
from imgui_bundle import imgui, implot  # noqa: E402

from app import DEFAULT_SCENE, PRESET_DIR  # noqa: E402
from app.errors import PsmlabError  # noqa: E402
from app.scene import load_scene, scene_settings  # noqa: E402
from app.settings import SCHEMA, SCHEMA_BY_KEY, Settings, load_preset  # noqa: E402
from app.ui import widgets  # noqa: E402
from app.ui.panels import SettingsPanel, TimingsPanel, scene_value  # noqa: E402
from app.ui.presets_panel import PresetsPanel  # noqa: E402


@pytest.fixture
def imgui_frame():
    """A Dear ImGui context with a display and no renderer: new_frame() ... render() works."""
    ctx = imgui.create_context()
    plot = implot.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = imgui.ImVec2(800, 1400)
    io.delta_time = 1 / 60
    # Textures are "handled" (never uploaded here), so the atlas builds as with the real renderer.
    io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
    yield
    implot.destroy_context(plot)
    imgui.destroy_context(ctx)


@pytest.fixture(scope="module")
def scene():
    return load_scene(DEFAULT_SCENE)


def test_every_key_has_a_widget_of_its_kind():
    panel = SettingsPanel()
    assert set(panel.widgets) == set(SCHEMA_BY_KEY)
    for s in SCHEMA:
        w = panel.widgets[s.key]
        inner = w.inner if s.nullable else w
        assert isinstance(w, widgets.Nullable) == s.nullable, s.key
        expected = {"int": widgets.Slider, "float": widgets.Slider, "bool": widgets.Checkbox, "choice": widgets.Combo,
                    "size": widgets.SizePicker, "vec3": widgets.DirectionAngles}[s.kind]
        if s.auto:  # a path key: auto, then its values, whatever its kind (app/profile.py)
            expected = widgets.AutoCombo
        assert isinstance(inner, expected), s.key


def test_wide_ranges_get_log_sliders():
    panel = SettingsPanel()
    assert panel.widgets["particles.count"].inner.log  # 0 .. 16M
    assert panel.widgets["particles.radius"].inner.log  # 1e-4 .. 100
    assert panel.widgets["render.exposure"].log  # 0.01 .. 16
    assert not panel.widgets["ssao.radius_px"].log  # 0 .. 512
    assert not panel.widgets["light.intensity"].log


@pytest.mark.parametrize("key", [s.key for s in SCHEMA])
def test_every_widget_writes_a_valid_value(key):
    s = SCHEMA_BY_KEY[key]
    widget = SettingsPanel().widgets[key]
    for raw in widget.domain():
        value = s.parse(widget.write(raw))  # raises SettingsError if the widget wrote junk
        if s.nullable and not raw[0]:
            assert value is None
        else:
            assert value is not None


def test_float32_slider_ends_are_clamped_into_range():
    # ImGui sliders are float32: float32(1e-4) < 1e-4 would be refused without the clamp.
    w = widgets.Slider(SCHEMA_BY_KEY["render.exposure"])
    assert float(np.float32(0.01)) < 0.01
    assert w.write(np.float32(0.01)) == 0.01
    inner = widgets.widget_for(SCHEMA_BY_KEY["particles.radius"]).inner
    assert inner.write(float(np.float32(1e-4))) == 1e-4


def test_round_trips():
    for s in SCHEMA:
        w = widgets.widget_for(s)
        inner = w.inner if s.nullable else w
        if s.auto:
            values = (False, True) if s.kind == "bool" else tuple(c for c in s.choices if c != "auto")
            assert [inner.write(i) for i in inner.domain()] == ["auto", *values], s.key
            assert all(s.parse(inner.write(i)) == inner.write(i) for i in inner.domain())
        elif s.kind == "choice":
            assert [inner.write(i) for i in inner.domain()] == list(s.choices)
        elif s.kind in ("int", "float"):
            for v in (s.lo, s.hi):
                assert inner.write(v) == s.parse(v)
        elif s.kind == "bool":
            assert inner.write(True) is True and inner.write(False) is False
    picker = widgets.SizePicker(SCHEMA_BY_KEY["render.size"])
    assert picker.write((0, (10, 10), (800, 600))) == (800, 600) and picker.follow_window
    for i, preset in enumerate(widgets.SIZE_PRESETS, start=1):
        assert picker.write((i, (10, 10), (800, 600))) == preset and not picker.follow_window
        assert picker.option_of(preset) == i
    assert picker.write((len(picker.options) - 1, (0, 99999), (1, 1))) == (1, 16384)
    angles = widgets.DirectionAngles(SCHEMA_BY_KEY["light.direction"])
    d = np.array([-0.55, -1.0, -0.35])
    from app import math3d

    back = np.array(angles.write(math3d.direction_angles(d)))
    assert np.allclose(back, d / np.linalg.norm(d), atol=1e-9)


def test_apply_goes_through_parse_and_copies():
    panel = SettingsPanel()
    s = Settings()
    out = panel.apply(s, "ssao.interleave", 0)
    assert out["ssao.interleave"] == 1 and s["ssao.interleave"] == 4
    out = panel.apply(s, "particles.count", (True, 123))
    assert out["particles.count"] == 123
    assert panel.apply(out, "particles.count", (False, None))["particles.count"] is None


def test_scene_values_for_nullable_keys(scene):
    assert scene_value(scene, "particles.count") == sum(e.count for e in scene.emitters)
    assert scene_value(scene, "particles.seed") == scene.emitters[0].seed
    assert np.allclose(scene_value(scene, "light.direction"), scene.light.direction)
    for s in SCHEMA:
        if s.nullable:
            assert s.parse(scene_value(scene, s.key)) is not None


def _draw_panel(panel, settings, scene, frames=2):
    new = None
    for _ in range(frames):
        imgui.new_frame()
        imgui.begin("psmlab")
        new = panel.draw(settings, scene, (640, 400), open_all=True) or new
        imgui.end()
        imgui.render()
    return new


# What each psm.mode shows of the particle-shadow keys, spelled out here (not from the techniques'
# settings_keys): the technique's own, what every technique shares, the path keys in their section.
SHARED = {"psm.mode", "psm.fetch", "psm.fetch_grid", "psm.memory_budget_mb"}
OWN = {"psm": {"psm.resolution", "psm.depth", "psm.format", "psm.coverage", "psm.coverage_tiles", "psm.keep_local"},
       "external": {"psm.resolution"}, "off": set(),
       "fom": {"fom.coefficients", "fom.window", "fom.resolution"},
       "moments": {"moments.basis", "moments.count", "moments.precision", "moments.quantize", "moments.bias",
                   "moments.overestimation", "moments.resolution"}}
SHADOW_GROUPS = ("psm", "fom", "moments")


def test_imgui_draws_a_widget_for_every_key_of_the_active_technique(imgui_frame, scene):
    from app.profile import PATH_KEYS

    paths = {pk.key for pk in PATH_KEYS}
    others = {s.key for s in SCHEMA if s.group not in SHADOW_GROUPS}
    drawn_anywhere = set()
    for mode, own in OWN.items():
        panel = SettingsPanel()
        base = scene_settings(scene)
        base.set("psm.mode", mode)
        assert _draw_panel(panel, base, scene) is None  # nothing clicked, nothing changed
        shadow = {k for k in panel.drawn_keys if k.split(".")[0] in SHADOW_GROUPS and k not in paths}
        assert shadow == SHARED | own, mode  # no other technique's controls
        assert panel.drawn_keys >= others | paths, mode
        drawn_anywhere |= panel.drawn_keys
    assert drawn_anywhere == set(SCHEMA_BY_KEY)  # every key has a control under some mode
    # With every override on and a fixed size, the inner controls draw too.
    panel = SettingsPanel()
    overridden = scene_settings(scene)
    overridden.update({s.key: scene_value(scene, s.key) for s in SCHEMA if s.nullable})
    overridden.set("render.size", (1920, 1200))
    panel.size_picker.follow_window = False
    _draw_panel(panel, overridden, scene)
    assert panel.drawn_keys >= {s.key for s in SCHEMA if s.nullable}
    assert imgui.get_draw_data().total_vtx_count > 1000


def test_controls_are_named_for_what_they_do_with_units():
    from app.ui.panels import control_name

    names = [control_name(s.key) for s in SCHEMA if s.group in SHADOW_GROUPS or s.group == "ssao"]
    assert "resolution" not in names  # three keys end in it: each says whose map it sizes
    assert control_name("psm.memory_budget_mb") == "memory budget (MiB)" and control_name("ssao.radius_px").endswith("(px)")
    assert len(set(names)) == len(names)


def test_the_panel_names_the_psm_precision_loss(imgui_frame, scene, monkeypatch):
    """Issue 36: the talk's RGBA8 loss of faint particles (frame.stats['psm.precision_loss'],
    app/shadows/psm/loss.py) is shown in the panel, headers open or not, and nothing when absent."""
    from app.ui import panels

    shown = []
    monkeypatch.setattr(panels, "warning_text", shown.append)
    panel = SettingsPanel()
    _draw_panel(panel, scene_settings(scene), scene, frames=1)
    assert shown == []
    panel.stats = {"psm.precision_loss": "PSM precision loss: ... Avoided by psm.voxelize=compute"}
    _draw_panel(panel, scene_settings(scene), scene, frames=1)
    assert shown == [panel.stats["psm.precision_loss"]]


def test_timings_stack_sums_to_total():
    t = TimingsPanel(history=8)
    for i in range(5):
        t.record([{"pass": "a", "last": 1.0 + i}, {"pass": "b", "last": 0.5}, {"pass": "c", "last": None}], 2.0)
    xs, bands, total = t.stacked()
    assert len(xs) == 5 and [b[0] for b in bands] == ["a", "b", "c"]
    assert np.allclose(bands[-1][2], total) and np.allclose(total, [1.5 + i for i in range(5)])
    assert np.allclose(bands[1][1], bands[0][2])  # each band starts where the one below ends


def test_shipped_presets_are_valid_and_change_settings(scene):
    names = {p.stem for p in PRESET_DIR.glob("*.toml")}
    assert {"quality", "balanced", "fast"} <= names
    loaded = {n: load_preset(PRESET_DIR / f"{n}.toml", scene_settings(scene)) for n in ("quality", "balanced", "fast")}
    assert loaded["fast"]["psm.resolution"] < loaded["quality"]["psm.resolution"]
    assert loaded["fast"]["ssao.samples"] < loaded["quality"]["ssao.samples"]


def test_preset_save_load_and_invalid_preset(tmp_path, scene):
    panel = PresetsPanel(folder=tmp_path)
    s = scene_settings(scene)
    s.update({"psm.resolution": 128, "ssao.interleave": 2, "light.direction": (0.1, -1.0, 0.2)})
    panel.name = "tuned"
    path = panel.save(s)
    assert path == tmp_path / "tuned.toml"
    back = panel.load(path, s, scene, keep_size=False)
    assert back == s
    bad = tmp_path / "bad.toml"
    bad.write_text("[psm]\nresolution = 100\n")
    with pytest.raises(PsmlabError, match="psm.resolution"):
        panel.load(bad, s, scene, keep_size=False)
    panel.name = "../../evil"
    assert panel.save(s).parent == tmp_path  # the name cannot leave the presets folder
    panel.name = "///"
    with pytest.raises(PsmlabError, match="preset name"):
        panel.save(s)


def test_crash_in_the_middle_of_a_preset_save_keeps_the_old_file(tmp_path, scene, monkeypatch):
    panel = PresetsPanel(folder=tmp_path)
    s = scene_settings(scene)
    panel.name = "p"
    path = panel.save(s)
    before = path.read_bytes()

    def disk_full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", disk_full)
    s2 = s.copy()
    s2.set("psm.resolution", 64)
    with pytest.raises(PsmlabError, match="No space left"):
        panel.save(s2, overwrite=True)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["p.toml"]  # no temporary file left behind
    assert not math.isnan(load_preset(path)["render.exposure"])


def test_scene_panel_switches_scenes_and_keeps_the_current_one_on_error(tmp_path):
    from app import DEFAULT_SCENE
    from app.scene import load_scene
    from app.ui.panels import ScenePanel

    (tmp_path / "good.toml").write_text(DEFAULT_SCENE.read_text())
    (tmp_path / "bad.toml").write_text("[camera]\nfov = 500\n")
    panel = ScenePanel(tmp_path)
    assert [p.name for p in panel.scenes()] == ["bad.toml", "good.toml"]
    current = load_scene(DEFAULT_SCENE)
    assert panel._try(tmp_path / "bad.toml") is None
    assert "fov" in panel.error and "500" in panel.error
    scene = panel._try(tmp_path / "good.toml")
    assert scene is not None and panel.error is None and scene.boxes == current.boxes


def test_timings_panel_switches_the_timers_to_each_pass_alone_and_forgets_the_other_mode(ctx):
    from app.gpu.timers import GpuTimers

    timers = GpuTimers(ctx)
    panel = TimingsPanel(history=8)
    with timers.scope("a"):
        pass
    panel.record([{"pass": "a", "last": 1.0}], 2.0)
    assert panel.apply_mode(timers) is False and timers.order == ["a"]  # same mode: nothing forgotten
    panel.serialize = True
    assert panel.apply_mode(timers) is True
    assert timers.serialize and timers.order == [] and not panel.history and not panel.cpu_ms
    panel.serialize = False
    assert panel.apply_mode(timers) is True and not timers.serialize
    assert ctx.error == "GL_NO_ERROR"
