"""Issue 7, fuzzing: the scene and preset parsers and --set parsing, fed random input, either
load valid settings or raise the documented PsmlabError (SettingsError / SceneError); never
another exception. Valid means every value passes its Setting.parse again unchanged, has the
schema's type and lies in its range."""
from __future__ import annotations

import math
import string

import pytest
from hypothesis import HealthCheck, example, given, settings, strategies as st

from app.errors import PsmlabError, SceneError, SettingsError
from app.scene import Scene, scene_from_dict
from app.settings import SCHEMA, SCHEMA_BY_KEY, Settings, load_preset, parse_assignment, settings_from_table

# ~200 examples per property, no deadline: the CI machine has 2 shared cores.
FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                        HealthCheck.function_scoped_fixture])

KEYS = [s.key for s in SCHEMA]
GROUP_NAMES = sorted({s.group for s in SCHEMA})
LEAF_NAMES = sorted({s.key.split(".", 1)[1] for s in SCHEMA})

# TOML-like leaves, with the edges that break parsers: NaN, Inf, huge and negative numbers.
numbers = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.integers(min_value=-5, max_value=5000),
    st.sampled_from([0, 1, -1, 10**12, 10**400, -(10**400), 2**63, 16_000_001]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e308, 1.5, 128.0, math.nan, math.inf, -math.inf]),
)
words = st.one_of(st.text(max_size=12), st.sampled_from(["", "x", "none", "scene", "true", "off", "128",
                                                         "1e9", "nan", "-inf", "64x64", "0x0", "1,2,3",
                                                         "0,0,0", "psm", "raster", "rgba8"]))
leaves = st.one_of(st.none(), st.booleans(), numbers, words,
                   st.lists(st.one_of(numbers, words), max_size=4))
values = st.recursive(leaves, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                      st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=8)


def schema_value(key):
    """Values aimed at one key: its choices and bounds, just outside them, and junk."""
    s = SCHEMA_BY_KEY[key]
    near = [v for v in (s.lo, s.hi) if v is not None]
    edges = [x + d for x in near for d in (-1, -1e-9, 0, 1e-9, 1)]
    return st.one_of(values, st.sampled_from(list(s.choices) + edges + [s.default] + (["auto", "AUTO "] if s.auto else []))
                     if (s.choices or edges)
                     else st.just(s.default),
                     st.lists(numbers, min_size=2, max_size=3))


setting_keys = st.one_of(st.sampled_from(KEYS), st.text(max_size=16),
                         st.builds(lambda g, n: f"{g}.{n}", st.sampled_from(GROUP_NAMES), st.sampled_from(LEAF_NAMES)))
assignments = st.one_of(
    st.text(max_size=40),
    st.builds(lambda k, v: f"{k}={v}", setting_keys, st.one_of(words, numbers.map(str), st.text(max_size=10))),
)
setting_tables = st.dictionaries(setting_keys, st.deferred(lambda: st.one_of(values, st.sampled_from(KEYS).flatmap(schema_value))),
                                 max_size=5)
nested_setting_tables = st.dictionaries(st.sampled_from(GROUP_NAMES + ["bogus"]),
                                        st.dictionaries(st.sampled_from(LEAF_NAMES + ["bogus"]), values, max_size=4),
                                        max_size=3)


def assert_valid_value(key, value):
    s = SCHEMA_BY_KEY[key]
    if value is None:
        assert s.nullable, key
        return
    if value == "auto":  # a path key's default: resolved per GPU (app/profile.py)
        assert s.auto, key
        return
    assert s.parse(value) == value, (key, value)
    if s.kind == "int":
        assert type(value) is int and s.lo <= value <= s.hi, (key, value)
    elif s.kind == "float":
        assert type(value) is float and math.isfinite(value) and s.lo <= value <= s.hi, (key, value)
    elif s.kind == "bool":
        assert type(value) is bool
    elif s.kind == "choice":
        assert value in s.choices and type(value) is type(s.default if s.default is not None else s.choices[0])
    elif s.kind == "size":
        assert len(value) == 2 and all(type(v) is int and s.lo <= v <= s.hi for v in value), (key, value)
    elif s.kind == "vec3":
        assert len(value) == 3 and all(type(v) is float and math.isfinite(v) for v in value), (key, value)
        norm = math.sqrt(sum(v * v for v in value))
        assert math.isfinite(norm) and norm > 0, (key, value)  # it can be made a unit direction


def assert_valid_settings(settings: Settings):
    values = settings.as_dict()
    assert set(values) == set(KEYS)
    for key, value in values.items():
        assert_valid_value(key, value)


@FUZZ
@given(assignments)
@example("light.direction=1e200,1e200,1e200")  # its length overflows: no unit direction
@example("particles.count=" + "9" * 5000)  # int() refuses > 4300 digits with ValueError
def test_set_parsing_yields_a_valid_value_or_a_settings_error(text):
    try:
        key, value = parse_assignment(text)
    except SettingsError:
        return
    assert_valid_value(key, value)


@FUZZ
@given(setting_tables)
@example({"light.direction": [1e308, 1e308, 1e308]})
@example({"particles.count": 10**400, "ssao.radius_px": 10**400})
def test_settings_update_is_valid_or_refused_and_all_or_nothing(table):
    s = Settings({"psm.resolution": 64})
    before = s.copy()
    try:
        s.update(table, "fuzz")
    except SettingsError:
        assert s == before
        return
    assert_valid_settings(s)


@FUZZ
@given(st.one_of(setting_tables, nested_setting_tables, values))
def test_settings_from_table_is_valid_or_refused(table):
    try:
        parsed = settings_from_table(table, "fuzz")
    except SettingsError:
        return
    s = Settings()
    s.update(parsed)
    assert_valid_settings(s)


SCENE_TABLES = {
    "camera": ["target", "distance", "yaw", "pitch", "fov", "near", "far"],
    "light": ["direction", "color"],
    "ground": ["size", "albedo"],
}
ARRAY_TABLES = {
    "boxes": ["center", "size", "albedo"],
    "emitters": ["count", "center", "extent", "shape", "radius", "alpha", "color", "seed", "motion"],
}
vec_values = st.one_of(st.lists(numbers, min_size=3, max_size=3), values)


def table_of(names):
    return st.dictionaries(st.sampled_from(names + ["bogus"]), st.one_of(vec_values, values, st.sampled_from(["sphere", "box"])),
                           max_size=len(names))


scene_dicts = st.fixed_dictionaries({}, optional={
    **{name: st.one_of(table_of(keys), values) for name, keys in SCENE_TABLES.items()},
    **{name: st.one_of(st.lists(table_of(keys), max_size=3), values) for name, keys in ARRAY_TABLES.items()},
    "settings": st.one_of(setting_tables, nested_setting_tables, values),
    "name": words,
    "bogus": values,
})


@FUZZ
@given(scene_dicts)
@example({"emitters": [{"count": 10**400}]})  # beyond float range: OverflowError before the fix
@example({"camera": {"target": [10**400, 0, 0], "fov": -(10**400)}})
@example({"light": {"direction": [1e308, 1e308, 0]}})
def test_scene_from_dict_is_a_valid_scene_or_a_scene_error(data):
    try:
        scene = scene_from_dict(data, "fuzz.toml")
    except SceneError:
        return
    assert isinstance(scene, Scene)
    for v in (scene.camera.distance, scene.camera.fov_y_deg, scene.camera.near, scene.camera.far, scene.ground_size):
        assert math.isfinite(v)
    assert scene.camera.near < scene.camera.far
    assert all(math.isfinite(c) for c in scene.light.direction) and any(scene.light.direction)
    for e in scene.emitters:
        assert type(e.count) is int and 0 <= e.count <= 16_000_000
        assert 0.0 <= e.alpha <= 1.0 and e.radius > 0 and e.shape in ("sphere", "box")
    s = Settings()
    s.update(scene.settings)
    assert_valid_settings(s)


# Random bytes, and random near-TOML text built from lines a preset could hold.
toml_values = st.one_of(st.sampled_from(["nan", "inf", "-inf", "+inf", "1e999", "1" + "0" * 400, "1" + "0" * 5000,
                                         "true", '"64x64"', "[1, 2]", "[0, 0, 0]", "{a = 1}", "1979-05-27",
                                         "0x7f", "'raw'", '"\\u0000"', "1_000_000_000_000", "-1", "128"]),
                        numbers.map(repr), st.text(alphabet=string.printable, max_size=8))
toml_lines = st.one_of(
    st.builds(lambda k, v: f"{k} = {v}", st.one_of(st.sampled_from(LEAF_NAMES), st.sampled_from(KEYS).map(lambda k: f'"{k}"'),
                                                   st.sampled_from(KEYS)), toml_values),
    st.sampled_from(GROUP_NAMES + ["settings", "bogus", "psm.x"]).map(lambda g: f"[{g}]"),
    st.text(alphabet=string.printable, max_size=20),
)
preset_bytes = st.one_of(
    st.binary(max_size=200),
    st.lists(toml_lines, max_size=8).map(lambda lines: "\n".join(lines).encode("utf-8", "surrogatepass")),
)


@FUZZ
@given(preset_bytes)
@example(b"[particles]\ncount = 1" + b"0" * 5000)  # tomllib raised a bare ValueError before the fix
@example(b"[light]\ndirection = [1e200, 1e200, 1e200]")
def test_load_preset_on_random_bytes_is_valid_or_a_settings_error(tmp_path, data):
    path = tmp_path / "fuzz_preset.toml"
    path.write_bytes(data)
    try:
        s = load_preset(path)
    except SettingsError as exc:
        assert str(path) in str(exc)
        return
    assert_valid_settings(s)


@FUZZ
@given(preset_bytes)
@example(b"[[emitters]]\ncount = 1" + b"0" * 400)
def test_load_scene_on_random_bytes_is_valid_or_a_scene_error(tmp_path, data):
    from app.scene import load_scene

    path = tmp_path / "fuzz_scene.toml"
    path.write_bytes(data)
    try:
        load_scene(path)
    except SceneError as exc:
        assert "fuzz_scene.toml" in str(exc)


def test_errors_are_psmlab_errors():
    # What the CLI turns into exit code 2 with no traceback.
    assert issubclass(SettingsError, PsmlabError) and issubclass(SceneError, PsmlabError)
    with pytest.raises(PsmlabError):
        parse_assignment("no equals sign")
