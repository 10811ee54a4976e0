"""The one schema: parse, refuse with a message naming key, value and what is allowed, round trip."""
import pytest

from app.errors import SettingsError
from app.settings import (SCHEMA, Settings, apply_assignments, load_preset, parse_assignment, save_preset,
                          to_toml)


def test_every_key_has_doc_and_valid_default():
    for s in SCHEMA:
        assert s.doc and "." in s.key
        if s.default is not None:
            assert s.parse(s.default) == s.default


@pytest.mark.parametrize("text, key, value", [
    ("psm.resolution=128", "psm.resolution", 128),
    ("ssao.interleave=2", "ssao.interleave", 2),
    ("render.size=1921x1201", "render.size", (1921, 1201)),
    ("psm.coverage=off", "psm.coverage", False),
    ("light.direction=0,-1,0", "light.direction", (0.0, -1.0, 0.0)),
    ("particles.count=scene", "particles.count", None),
    ("ssao.radius_px=0", "ssao.radius_px", 0.0),
])
def test_parse_assignment(text, key, value):
    assert parse_assignment(text) == (key, value)


@pytest.mark.parametrize("text, words", [
    ("psm.resolutoin=128", ["unknown setting", "psm.resolutoin", "psm.resolution"]),
    ("psm.resolution=100", ["psm.resolution", "'100'", "64 | 128"]),
    ("ssao.samples=64", ["ssao.samples", "'64'", "[4, 32]"]),
    ("ssao.radius_px=nan", ["ssao.radius_px", "nan"]),
    ("ssao.radius_px=inf", ["ssao.radius_px"]),
    ("particles.count=1000000000000", ["particles.count", "1000000000000"]),
    ("particles.count=-1", ["particles.count"]),
    ("light.direction=0,0,0", ["light.direction", "not all zero"]),
    # issue 36: the rule is a squared length of at least 1e-12, and the message says so
    ("light.direction=1e-30,-1e-30,0", ["light.direction", "squared length of at least 1e-12"]),
    ("render.size=0x10", ["render.size", "WxH"]),
    ("psm.coverage=maybe", ["psm.coverage", "true | false"]),
    ("nokey", ["KEY=VALUE"]),
])
def test_refusals_name_key_value_and_allowed(text, words):
    with pytest.raises(SettingsError) as e:
        parse_assignment(text)
    for w in words:
        assert w in str(e.value)


def test_update_is_all_or_nothing():
    s = Settings()
    with pytest.raises(SettingsError):
        s.update({"psm.resolution": 128, "ssao.samples": 999})
    assert s["psm.resolution"] == 256


def test_light_direction_at_the_length_rule():
    assert parse_assignment("light.direction=1e-6,0,0")[1] == (1e-6, 0.0, 0.0)  # squared length 1e-12: allowed
    with pytest.raises(SettingsError):
        parse_assignment("light.direction=9.9e-7,0,0")


@pytest.mark.parametrize("layer", ["update", "set", "assignments"])
def test_coverage_tiles_above_the_resolution_are_refused_naming_both_keys(layer):
    s = Settings({"psm.resolution": 32})
    with pytest.raises(SettingsError) as e:
        if layer == "update":
            s.update({"psm.coverage_tiles": 64})
        elif layer == "set":
            s.set("psm.coverage_tiles", 64)
        else:
            apply_assignments(Settings(), ["psm.coverage_tiles=64", "psm.resolution=32"])
    assert "psm.coverage_tiles" in str(e.value) and "psm.resolution" in str(e.value)
    assert s["psm.coverage_tiles"] == 32  # all or nothing
    s.update({"psm.coverage_tiles": 64, "psm.resolution": 64})  # together, in one change: allowed
    assert s["psm.coverage_tiles"] == 64


def test_toml_round_trip(tmp_path):
    s = apply_assignments(Settings(), ["render.size=640x360", "light.direction=0.1,-1,0.2", "psm.format=optical_depth",
                                       "ssao.blur=true", "particles.alpha=0.25"])
    path = save_preset(s, tmp_path / "p.toml")
    assert load_preset(path) == s
    assert "[psm]" in to_toml(s)


def test_preset_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[psm]\nresolution = 128\nmode = \n")
    with pytest.raises(SettingsError, match=r"bad\.toml.*line 3"):
        load_preset(bad)
    bad.write_text("[psm]\nresolution = 100\n")
    with pytest.raises(SettingsError, match=r"bad\.toml.*psm\.resolution.*100"):
        load_preset(bad)
    with pytest.raises(SettingsError, match="no such preset"):
        load_preset(tmp_path / "missing.toml")
    with pytest.raises(SettingsError, match="is a directory"):
        load_preset(tmp_path)


def test_layered_settings_orders_the_layers(tmp_path):
    from app.settings import layered_settings

    preset = tmp_path / "p.toml"
    preset.write_text("[psm]\nresolution = 64\ndepth = 32\n")
    scene = {"psm.resolution": 256, "psm.depth": 256, "ssao.radius_px": 8.0, "render.time": 1.0}
    sweep = {"psm.resolution": 128, "ssao.radius_px": 16.0}
    s = layered_settings(scene, sweep=sweep, sweep_where="test", preset=preset,
                         assignments=["psm.depth=128"], time=2.5, size="320x200")
    assert s["psm.resolution"] == 64     # preset over sweep over scene
    assert s["psm.depth"] == 128         # --set over preset
    assert s["ssao.radius_px"] == 16.0   # sweep over scene
    assert s["render.time"] == 2.5 and s["render.size"] == (320, 200)  # --time/--size last
    assert s["ssao.samples"] == Settings()["ssao.samples"]  # untouched keys keep the schema's default
    with pytest.raises(SettingsError, match="test"):
        layered_settings({}, sweep={"psm.resolution": 3}, sweep_where="test")
