"""auto: every path key resolves to a real value from a device profile or the built-in rule
(app/profile.py); a profile for another GPU is ignored; a malformed or stale one is refused with
its file and key named and the built-in rule used; captures with auto equal captures with the
resolved values pinned."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.profile import (ASSET_PROFILES, AUTO, PATH_KEYS, Choice, DeviceProfile, ProfileError, Resolution,
                         find_profile, load_profile, parse_profile, resolve)
from app.settings import SCHEMA, SCHEMA_BY_KEY, Settings
from tests.conftest import small_settings

H200 = "NVIDIA H200/PCIe/SSE2"


def _write(folder: Path, name: str, prof: DeviceProfile) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(prof.to_toml())
    return path


def _all_non_reference(renderer: str) -> DeviceProfile:
    """A profile choosing, for every key, a candidate other than its reference (so a test can
    tell the profile's value from the fallback's)."""
    prof = DeviceProfile(renderer, date="2026-01-01")
    for pk in PATH_KEYS:
        pick = lambda ref: next(c for c in pk.candidates if c != ref)
        value = {n: pick(r) for n, r in pk.reference.items()} if pk.per else pick(pk.reference)
        prof.choices[pk.key] = Choice(value, "test")
    return prof


def test_every_auto_setting_is_a_path_key_with_real_candidates():
    autos = {s.key for s in SCHEMA if s.auto}
    assert autos == {pk.key for pk in PATH_KEYS}
    for pk in PATH_KEYS:
        s = SCHEMA_BY_KEY[pk.key]
        assert s.default == AUTO, pk.key
        allowed = (False, True) if s.kind == "bool" else s.choices
        assert set(pk.candidates) <= set(allowed), pk.key
        refs = pk.reference.values() if pk.per else (pk.reference,)
        assert all(r in pk.candidates for r in refs), pk.key
        assert s.parse("auto") == AUTO and AUTO not in pk.candidates
    assert "layers_oct" not in dict((p.key, p) for p in PATH_KEYS)["ssao.normal_fetch"].candidates  # a trade


def test_resolve_takes_the_profile_else_the_reference():
    prof = _all_non_reference(H200)
    res = Resolution(H200, prof, "profile")
    s = Settings()
    out, origins = resolve(s, res)
    assert not any(v == AUTO for v in out.as_dict().values())
    for pk in PATH_KEYS:
        want = prof.choices[pk.key].value[s[pk.per]] if pk.per else prof.choices[pk.key].value
        assert out[pk.key] == want and origins[pk.key] == (want, "profile"), pk.key
    ref, origins = resolve(s, Resolution(H200, None, "reference"))
    for pk in PATH_KEYS:
        assert ref[pk.key] == pk.reference_for(s) and origins[pk.key][1] == "reference"
    # a pinned key stays pinned; a per-key follows the factor it is chosen per
    pinned = Settings({"psm.voxelize": "binned", "ssao.interleave": 2})
    out, origins = resolve(pinned, res)
    assert out["psm.voxelize"] == "binned" and "psm.voxelize" not in origins
    assert out["ssao.group_shape"] == prof.choices["ssao.group_shape"].value[2]


def test_a_profile_for_another_gpu_is_ignored_and_its_own_is_found(tmp_path):
    _write(tmp_path, "other.toml", _all_non_reference("Some Other GPU"))
    res = find_profile(H200 + " (not shipped)", folders=[tmp_path])
    assert res.how == "reference" and res.profile is None
    mine = _write(tmp_path, "mine.toml", _all_non_reference("My GPU"))
    res = find_profile("My GPU", folders=[tmp_path])
    assert res.how == "profile" and res.profile.path == mine


@pytest.mark.parametrize("edit, named", [
    (lambda t: t.replace('[device]', 'colour = "red"\n[device]'), "unknown key 'colour'"),
    (lambda t: t.replace('[choices."psm.voxelize"]', '[choices."psm.voxelise"]'), 'choices."psm.voxelise"'),
    (lambda t: t.replace('value = "binned"', 'value = "tessellated"', 1), "psm.voxelize = 'tessellated'"),
    (lambda t: t.replace("version = 1", "version = 99"), "version = 99"),
    (lambda t: t + "\n[[[", "not a readable TOML profile"),
])
def test_a_malformed_or_stale_profile_is_refused_naming_file_and_key(tmp_path, edit, named):
    prof = _all_non_reference("My GPU")
    prof.choices["psm.voxelize"] = Choice("binned", "test")
    path = _write(tmp_path, "mine.toml", prof)
    path.write_text(edit(path.read_text()))
    with pytest.raises(ProfileError) as err:
        load_profile(path)
    assert str(path) in str(err.value) and named in str(err.value)
    res = find_profile("My GPU", folders=[tmp_path])  # refused whole: the built-in rule
    assert res.how == "reference" and len(res.problems) == 1 and named in res.problems[0]
    out, origins = resolve(Settings(), res)
    assert out["psm.voxelize"] == "raster" and origins["psm.voxelize"][1] == "reference"


def test_the_shipped_profiles_parse_and_the_built_in_rule_takes_their_kind():
    shipped = sorted(ASSET_PROFILES.glob("*.toml"))
    profiles = [load_profile(p) for p in shipped]
    names = {p.renderer for p in profiles}
    assert H200 in names and any("llvmpipe" in n for n in names)
    for prof in profiles:  # every key measured: the profiles psmlab ships resolve every auto
        assert set(prof.choices) >= {pk.key for pk in PATH_KEYS if pk.key != "particles.expand" or prof.software}, prof.renderer
    hw = find_profile("An Unmeasured GPU 9000")
    assert hw.how == "kind" and hw.profile.renderer == H200
    sw = find_profile("llvmpipe (LLVM 99.0.0, 512 bits)")
    assert sw.how == "kind" and sw.profile.software and "calibrate" in sw.describe()


def test_a_profile_from_a_bench_run_takes_its_decisions():
    results = Path(__file__).resolve().parents[2] / "shared" / "measurements" / "2026-12-25-h200" / "results.json"
    if not results.exists():
        pytest.skip("../shared/measurements is not beside this checkout")
    from app.bench.calibrate import profile_from_bench
    from app.bench.merge import load_results

    made = profile_from_bench(load_results(results))
    # what the run measured (its tables.md, "Defaults this run decides"), spelled independently
    want = {"render.gbuffer_path": "compute", "render.composite_path": "compute", "render.output_path": "compute",
            "render.screen_group_shape": "16x16", "ssao.path": "compute", "ssao.normal_fetch": "full",
            "ssao.fused_interleave": True, "psm.map_accumulate": "binned", "particles.upsample_path": "compute",
            "psm.voxelize": "compute", "particles.blend": "tiled", "particles.resolution": "full"}
    assert {k: made.choices[k].value for k in want} == want
    assert made.choices["ssao.group_shape"].value == {1: "16x8", 2: "16x8", 4: "8x8"}
    assert made.choices["render.gbuffer_path"].ms == {"fragment": pytest.approx(2.2364, abs=1e-4),
                                                      "compute": pytest.approx(0.4929, abs=1e-4)}


def test_frames_run_resolved_settings_and_auto_equals_pinned(ctx, default_scene, tmp_path, monkeypatch):
    """A capture with every path key auto equals one with the resolved values pinned, and the
    passes never see auto."""
    from app.capture import render_headless

    s = small_settings(default_scene)
    renderer, frame = render_headless(ctx, default_scene, s)
    try:
        assert not [k for k, v in frame.settings.as_dict().items() if v == AUTO]
        auto_image = renderer.read_color()
        choices = renderer.auto_choices()
        assert set(choices) == {pk.key for pk in PATH_KEYS}
    finally:
        renderer.release()
    pinned = s.copy()
    pinned.update({k: v for k, (v, _) in choices.items()})
    renderer, _ = render_headless(ctx, default_scene, pinned)
    try:
        assert renderer.auto_choices() == {}
        assert np.array_equal(renderer.read_color(), auto_image)
    finally:
        renderer.release()
