"""psmlab calibrate on this GPU (llvmpipe here, small so it runs in the suite's time): it measures
every path key, writes a profile that resolves every auto, prints its table, and refuses bad input
by name (exit 2). (That auto renders as its resolved values pinned: tests/test_profile.py.)"""
from __future__ import annotations

from app.profile import PATH_KEYS, find_profile, load_profile, resolve
from app.settings import Settings
from tests.test_reliability import assert_refused, psmlab

SMALL = ["--size", "64x36", "--frames", "1", "--warmup", "0", "--set", "psm.resolution=32", "--set", "psm.depth=16",
         "--set", "particles.count=512", "--set", "render.shadow_map_size=512", "--set", "fom.resolution=32",
         "--set", "moments.resolution=32"]


def test_calibrate_measures_every_path_key_and_its_profile_resolves_every_auto(tmp_path):
    out = tmp_path / "p.toml"
    run = psmlab("calibrate", *SMALL, "--out", out, timeout=600)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    prof = load_profile(out)
    assert set(prof.choices) == {pk.key for pk in PATH_KEYS}
    for pk in PATH_KEYS:
        c = prof.choices[pk.key]
        values = c.value.values() if pk.per else (c.value,)
        assert all(v in pk.candidates for v in values), pk.key
        timed = c.ms if not pk.per else {k: v for per in c.ms.values() for k, v in per.items()}
        assert timed and all(v > 0 for v in timed.values()), pk.key  # every candidate it chose from was timed
        assert f"`{pk.key}`" in run.stdout
    assert f"wrote {out}" in run.stdout and "ms per value" in run.stdout
    # the particle path's candidates were held to the error bar: their errors are written beside them
    assert "mean" in prof.choices["particles.blend"].note and "p99" in prof.choices["particles.blend"].note
    res = find_profile(prof.renderer, folders=[tmp_path])
    resolved, origins = resolve(Settings(), res)
    assert all(origin == "profile" for _, origin in origins.values()) and len(origins) == len(PATH_KEYS)
    assert "auto" not in resolved.as_dict().values()


def test_calibrate_refuses_bad_input_by_name(tmp_path):
    assert_refused(psmlab("calibrate", "--keys", "psm.resolution", "--out", tmp_path / "p.toml"),
                   "psm.resolution", "not a setting auto resolves")
    assert_refused(psmlab("calibrate", "--out", tmp_path / "p.json"), "--out", ".toml")
    assert_refused(psmlab("calibrate", "--frames", "0", "--out", tmp_path / "p.toml"), "--frames 0")
    assert_refused(psmlab("calibrate", "--from-bench", tmp_path / "absent.json", "--out", tmp_path / "p.toml"),
                   "absent.json")
    assert not (tmp_path / "p.toml").exists()
