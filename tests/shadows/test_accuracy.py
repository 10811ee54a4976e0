"""The error table (app/shadows/accuracy.py) and ``psmlab transmittance`` (app/shadows/sampling.py)
against the exact float64 reference."""
from __future__ import annotations

import os

import numpy as np
import pytest

from app import DEFAULT_SCENE
from app.reference.transmittance import reference_points, reference_transmittance
from app.scene import light_direction, particles_at
from app.shadows.accuracy import error_table
from conftest import small_settings
from shadow_frames import park_framebuffer  # noqa: F401 (fixture)


def test_psm_agrees_with_exact_reference_at_64_and_128(ctx, default_scene):
    rows = error_table(default_scene, [
        small_settings(default_scene, **{"psm.resolution": r, "psm.depth": r, "psm.format": f})
        for r in (64, 128) for f in ("rgba8", "optical_depth")], ctx=ctx, n_cloud=1024, grid=24)
    by = {(r["resolution"], r["format"]): r for r in rows}
    for (res, fmt), r in by.items():
        assert r["particles"] == 2048 and r["cloud_n"] == 1024 and r["receivers_n"] > 500
        # Stated tolerances (the one-slice smear inside the cloud, texel size on receivers).
        assert r["cloud_rmse"] < (0.03 if res == 64 else 0.02), r
        assert r["receivers_rmse"] < (0.012 if res == 64 else 0.006), r
        assert r["all_max"] < 0.25, r
    for fmt in ("rgba8", "optical_depth"):
        assert by[(128, fmt)]["all_rmse"] < by[(64, fmt)]["all_rmse"]


def psmlab(*args) -> int:
    """The CLI in its own process: it makes (and releases) its own EGL context, which must not
    happen inside the test session's (the thread's current context would change)."""
    import subprocess
    import sys

    from app import ROOT

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "app", *args], cwd=ROOT, env=env, capture_output=True).returncode


def test_commands_round_trip_against_the_reference(tmp_path):
    common = ["--set", "particles.count=800", "--set", "psm.resolution=64", "--set", "psm.depth=64", "--time", "1.5"]
    assert psmlab("export-particles", *common, "--out", str(tmp_path / "p.npz")) == 0
    d = np.load(tmp_path / "p.npz")
    assert d["position"].shape == (800, 3) and d["radius"].shape == (800,) and d["alpha"].shape == (800,)
    from app.scene import load_scene, scene_settings

    scene = load_scene(DEFAULT_SCENE)
    s = scene_settings(scene)
    s.update({"particles.count": 800, "render.time": 1.5})
    # what the GPU computed (read back), within float tolerance of the numpy closed form
    np.testing.assert_allclose(d["position"], particles_at(scene, s).position, rtol=0, atol=1e-4)
    assert np.allclose(d["light_dir"], light_direction(scene, s)) and np.linalg.norm(d["light_dir"]) == pytest.approx(1)
    class P:
        count = 800
        position, radius, alpha = d["position"], d["radius"], d["alpha"]
    ps = reference_points(scene, P, d["light_dir"], n_cloud=400, grid=12)
    np.save(tmp_path / "x.npy", ps.points)
    assert psmlab("transmittance", *common, "--points", str(tmp_path / "x.npy"), "--out", str(tmp_path / "t.npy")) == 0
    t = np.load(tmp_path / "t.npy")
    exact = reference_transmittance(d["position"], d["radius"], d["alpha"], d["light_dir"], ps.points)
    assert t.shape == (len(ps.points),) and np.isfinite(t).all()
    assert np.sqrt(np.mean((t - exact) ** 2)) < 0.03
    np.save(tmp_path / "bad.npy", np.zeros((4, 2)))
    assert psmlab("transmittance", "--points", str(tmp_path / "bad.npy"), "--out", str(tmp_path / "t2.npy")) == 2
    assert not (tmp_path / "t2.npy").exists()


def test_fetch_table_statistics_by_hand():
    """Three covered pixels of a 4x2 view, off by 0, 4 and 12 8-bit steps (one of them > 8)."""
    from app.commands.accuracy import format_fetch_table

    none = np.zeros((2, 4, 3))
    pixel = none.copy()
    pixel[0, :3] = 100.0  # covered: more than 2 steps from the view without particles
    pixel[1, 0] = 1.0  # 1 step: not covered
    particle = pixel.copy()
    particle[0, 1, 2] += 4.0
    particle[0, 2, 0] -= 12.0
    particle[1, 3] = 50.0  # a difference where particles cover nothing: not counted
    table = format_fetch_table(pixel, particle, none, (4, 2))
    # mean 16/3; p99 of (0, 4, 12), linearly interpolated: 4 + 0.98 * 8 = 11.84
    assert "over the 3 pixels particles cover at 4x2" in table
    assert table.rstrip().splitlines()[-1] == "| 5.33 | 11.8 | 12 | 33.3% |"


def test_fetch_table_of_a_view_without_particles_has_no_statistics(tmp_path):
    """particles.count=0 is a valid scene: np.percentile of no pixels raised IndexError."""
    import subprocess
    import sys

    from app import ROOT

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "app", "accuracy", "--suite", "fetch", "--size", "64x48", "--set",
                           "particles.count=0", "--set", "psm.resolution=32"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert "over the 0 pixels particles cover at 64x48" in proc.stdout and "| — | — | — | — |" in proc.stdout
    from app.commands.accuracy import format_fetch_table

    same = np.full((2, 3, 3), 40.0)
    table = format_fetch_table(same, same, same, (3, 2))
    assert "over the 0 pixels particles cover at 3x2" in table
    assert table.rstrip().splitlines()[-1] == "| — | — | — | — |"
