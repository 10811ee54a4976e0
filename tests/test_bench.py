"""psmlab bench: the --quick smoke run on llvmpipe (files, columns, ordered percentiles, real
accuracy numbers), the Pareto front, and the targets/tables logic over the full sweep's own
configurations with hand-made timings. No GPU time is ever asserted."""
from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import subprocess
import sys
from argparse import Namespace
from pathlib import Path

import numpy as np
import pytest

from app import DEFAULT_SCENE, ROOT, bench


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "app", "bench", "--quick", "--out", str(out), "--json"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    return proc, out


def test_quick_bench_exits_0_and_writes_json_csv_tables(quick_run):
    proc, out = quick_run
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc == json.loads((out / "results.json").read_text())
    assert doc["quick"] and doc["device"]["renderer"] and doc["date"]
    assert {c["suite"] for c in doc["configs"]} == {"psm", "ssao"}
    assert doc["cpu"] and doc["bandwidth"]
    assert "configurations" in proc.stderr and "bench [" in proc.stderr  # the count and the progress bar
    with open(out / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == bench.CSV_COLUMNS
        rows = list(reader)
    assert {r["suite"] for r in rows} == {"psm", "ssao", "cpu", "bandwidth"}
    timed = [r for r in rows if r["median_ms"]]
    assert timed
    for r in timed:
        assert float(r["p10_ms"]) <= float(r["median_ms"]) <= float(r["p90_ms"]), r
    tables = (out / "tables.md").read_text()
    assert "0.58" in tables and "3.47" in tables and doc["device"]["renderer"] in tables
    assert "model 4x4" in tables and "cpu.frame" in {r["scope"] for r in rows}


def test_quick_bench_measures_each_pass_and_its_settings(quick_run):
    proc, _ = quick_run
    doc = json.loads(proc.stdout)
    for c in doc["configs"]:
        s = c["settings"]
        assert c["scopes"], c["note"]
        for stats in list(c["scopes"].values()) + list(c["totals"].values()):
            if stats["n"]:
                assert stats["p10_ms"] <= stats["median_ms"] <= stats["p90_ms"]
        if c["suite"] == "psm":
            assert s["ssao.enabled"] is False  # only what the configuration is about
            assert not any(k.startswith("ssao.") for k in c["scopes"])
            if s["psm.mode"] == "external":
                want = {"psm.external"}
            elif s["psm.voxelize"] == "raster":
                want = {"psm.clear", "psm.voxelize", "psm.propagate"}
            else:  # the compute voxelization's clear is folded into its propagation
                want = {"psm.voxelize", "psm.propagate"}
                assert "psm.clear" not in c["scopes"]
            assert want <= set(c["scopes"])
            assert "psm.total" in c["totals"]
        else:
            assert s["psm.mode"] == "off" and s["particles.count"] == 0
            assert not any(k.startswith("psm.") for k in c["scopes"])
            want = {"ssao.ao"} if s["ssao.interleave"] == 1 else {"ssao.deinterleave", "ssao.ao", "ssao.interleave"}
            assert want <= set(c["scopes"])
    cpu = doc["cpu"][0]
    assert {"cpu.particles_at", "cpu.upload", "cpu.sort", "cpu.rest"} <= set(cpu["parts"])
    assert cpu["parts"]["cpu.rest"]["median_ms"] >= 0  # the parts are inside the frame's measure
    assert cpu["profile"] and cpu["per_particle_python_calls"] == []


def test_quick_bench_accuracy_comes_from_the_references(quick_run):
    proc, _ = quick_run
    doc = json.loads(proc.stdout)
    have = {"psm": importlib.util.find_spec("app.reference.transmittance") is not None,
            "ssao": importlib.util.find_spec("app.ssao.reference") is not None}
    for c in doc["configs"]:
        acc = c["accuracy"]
        if have[c["suite"]]:
            assert acc["value"] is not None and math.isfinite(acc["value"]) and acc["value"] >= 0, acc
        else:
            assert acc["value"] is None and "missing" in acc["note"]
    if have["psm"]:
        dense = [c for c in doc["configs"] if c["suite"] == "psm" and c["scene"] == "dense"]
        psm = min(c["accuracy"]["value"] for c in dense if c["settings"]["psm.mode"] == "psm")
        external = [c["accuracy"]["value"] for c in dense if c["settings"]["psm.mode"] == "external"][0]
        assert psm < external / 3  # the external map has no self-shadowing inside the cloud


def test_quick_bench_plots_or_says_why_not(quick_run):
    proc, out = quick_run
    if importlib.util.find_spec("matplotlib") is None:
        assert "matplotlib is not installed" in proc.stderr
    else:
        for name in ("psm_pareto.png", "ssao_pareto.png"):
            assert (out / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_frames_is_a_user_error():
    from app.cli import main

    assert main(["bench", "--frames", "0", "--quick"]) == 2
    assert main(["bench", "--set", "psm.resolution=7", "--quick"]) == 2


def test_pareto_front_on_hand_made_points():
    pts = [(1.0, 0.5), (2.0, 0.2), (1.5, 0.6), (3.0, 0.2), (4.0, 0.05), (0.5, 0.9), (2.5, 0.1), (None, 0.0), (0.4, None)]
    assert bench.pareto_front(pts) == [5, 0, 1, 6, 4]
    assert bench.pareto_front([]) == []
    assert bench.pareto_front([(1.0, 1.0), (1.0, 1.0)]) == [0]
    assert bench.pareto_front([(2.0, 1.0), (1.0, 1.0)]) == [1]


def test_percentiles_and_frame_sums():
    p = bench.percentiles(range(101))
    assert (p["p10_ms"], p["median_ms"], p["p90_ms"], p["n"]) == (10.0, 50.0, 90.0, 101)
    assert bench.percentiles([])["median_ms"] is None
    sums = bench.frame_sums({"a": [1, 2, 3], "b": [10, 20], "c": []}, ["a", "b", "c"])
    assert sums == [12.0, 23.0]  # aligned at the last frame


def _hand_made_run():
    """Rows for every configuration of the full sweeps, with timings chosen by hand."""
    args = Namespace(scene=str(DEFAULT_SCENE), preset=None, assignments=[], time=None, size=None)
    scenes = bench.BenchScenes(args)
    doc = {"configs": [], "date": "2013-03-25T00:00:00", "device": {"renderer": "hand-made", "vendor": "-", "version": "-"},
           "command": "test", "frames": 5, "warmup": 0, "quick": False, "notes": [], "cpu": [],
           "cache_model": [{"size": [1920, 1200], "radius_px": 128.0, "samples": 16,
                            "hit_rates": [{"interleave": 1, "hit_rate": 0.1}, {"interleave": 4, "hit_rate": 0.7}]}],
           "bandwidth": [{"id": "bench.copy_256MiB", "scope": "bench.copy_256MiB", "bytes_copied": 256 << 20,
                          "bytes_moved": 512 << 20, "median_ms": 0.2, "p10_ms": 0.2, "p90_ms": 0.2, "n": 5,
                          "gb_per_s": (512 << 20) / 0.2e-3 / 1e9}]}
    for i, cfg in enumerate(bench.psm_configs(False) + bench.ssao_configs(False)):
        s = scenes.settings(cfg)
        row = bench.new_row(cfg, s, scenes.scenes[cfg.scene], i)
        v = s.as_dict()
        if cfg.suite == "psm":
            scale = (v["psm.resolution"] / 256) ** 2
            prop = 0.04 * scale / (4.0 if v["psm.coverage"] and cfg.scene == "sparse" else 1.0)
            voxelize = (0.05 if v["psm.voxelize"] == "raster" else 0.03) * scale
            samples = {"psm.voxelize": [voxelize] * 5, "psm.propagate": [prop] * 5,
                       "particles": [0.3] * 5}
            if v["psm.voxelize"] == "raster":
                samples["psm.clear"] = [0.01] * 5
        else:
            n = v["ssao.interleave"]
            w, h = v["render.size"]
            ao = (3.0 if n == 1 else 1.0) * w * h / (1920 * 1200) * (0.1 if v["ssao.path"] == "compute" else 1.0)
            samples = {"ssao.ao": list(np.linspace(ao * 0.9, ao * 1.1, 5))}
            if n > 1:
                samples.update({"ssao.deinterleave": [0.01] * 5, "ssao.interleave": [0.01] * 5})
        bench.add_timings(row, samples)
        row["accuracy"] = {"metric": "rmse", "value": 1.0 / v["psm.resolution"] if cfg.suite == "psm" else 0.01 * n,
                           "note": ""}
        doc["configs"].append(row)
    doc["cpu"] = [{"id": "cpu-001", "scene": "default", "particles": 8192, "settings": {"render.size": [640, 360]},
                   "swept": {"particles.count": 8192}, "frame": bench.percentiles([1.2] * 3),
                   "parts": {"cpu.sort": bench.percentiles([0.3] * 3), "cpu.rest": bench.percentiles([0.9] * 3)},
                   "profile": [], "per_particle_python_calls": []}]
    doc["targets"] = bench.check_targets(doc)
    return doc


def test_targets_from_the_full_sweep_configurations():
    doc = _hand_made_run()
    assert all(row["measured"] is not None for row in doc["targets"]), [r["target"] for r in doc["targets"] if r["measured"] is None]
    psm_off = next(r for r in doc["targets"] if "coverage off: clear" in r["target"])
    assert psm_off["measured"] == pytest.approx(0.07) and psm_off["met"]  # the compute voxelization's
    assert "raster voxelization here: 0.100 ms" in psm_off["baseline"]
    big = next(r for r in doc["targets"] if "512²x256" in r["target"])
    assert big["measured"] == pytest.approx(4 * 0.07) and big["met"]
    sparse = next(r for r in doc["targets"] if "sparse" in r["target"])
    assert sparse["measured"] == pytest.approx(4.0) and sparse["met"]
    dense = next(r for r in doc["targets"] if "dense" in r["target"])
    assert dense["measured"] == pytest.approx(1.0) and dense["met"]
    bw = next(r for r in doc["targets"] if "bandwidth" in r["target"] and "compute" in r["target"])
    prop_gbs = (256 * 256 * 256 * 4 + 256 * 256 * 64 * 4) / 0.04e-3 / 1e9  # accumulator read + array written
    assert bw["measured"] == pytest.approx(prop_gbs / ((512 << 20) / 0.2e-3 / 1e9)) and bw["met"]
    bw = next(r for r in doc["targets"] if "bandwidth" in r["target"] and "raster" in r["target"])
    prop_gbs = 2 * 256 * 256 * 64 * 4 / 0.04e-3 / 1e9  # in place: the array read + written
    assert bw["measured"] == pytest.approx(prop_gbs / ((512 << 20) / 0.2e-3 / 1e9)) and bw["met"] is False
    raster = [r for r in doc["targets"] if r["target"].startswith("SSAO raster")]
    # full-res 3 units vs 4x4 1 unit + 0.02 ms of (de)interleaving
    assert raster[0]["measured"] == pytest.approx(3.0 / 1.02) and raster[0]["met"]
    assert raster[1]["measured"] < 3.0 and raster[1]["met"] is False
    compute_limit = next(r for r in doc["targets"] if r["target"].startswith("SSAO compute 2560x1600 4x4"))
    assert compute_limit["measured"] == pytest.approx(0.1 * 16 / 9 + 0.02) and compute_limit["met"] is False
    compute_ratio = next(r for r in doc["targets"] if r["target"].startswith("SSAO compute 2560x1600:"))
    assert compute_ratio["measured"] == pytest.approx((0.3 * 16 / 9) / (0.1 * 16 / 9 + 0.02))


def test_tables_quote_the_talk_beside_this_run(tmp_path):
    doc = _hand_made_run()
    md = bench.tables_markdown(doc)
    assert ("| total | 0.58 | 0.100 [0.100–0.100] | 0.070 [0.070–0.070] | 0.50 | 0.100 [0.100–0.100] "
            "| 0.070 [0.070–0.070] |") in md
    assert "| full-res jittered | 3.47 |" in md and "| full-res jittered | 9.25 |" in md
    assert "| 1920x1200 | 38% | 10.0% | — | 67% | 70.0% |" in md
    cpu = next(r for r in doc["targets"] if r["target"].startswith("CPU"))
    assert cpu["measured"] == pytest.approx(1.2) and cpu["met"] is False
    assert md.count("**missed**") == 5 and "hand-made" in md and "2013-03-25" in md
    written = bench.write_results(doc, tmp_path, plots=importlib.util.find_spec("matplotlib") is not None)
    assert Path(written["tables"]).read_text() == md
    if importlib.util.find_spec("matplotlib") is not None:
        assert sorted(Path(p).name for p in written["plots"]) == [
            "psm_pareto.png", "psm_talk_bars.png", "ssao_pareto.png", "ssao_talk_bars.png"]


def test_sparse_scene_leaves_most_light_rays_empty():
    from app.shadows.psm.volume import fit_particles
    from app.scene import light_direction, load_scene, particles_at, scene_settings

    scene = load_scene(bench.SPARSE_SCENE)
    s = scene_settings(scene)
    p = particles_at(scene, s)
    vol = fit_particles(p, light_direction(scene, s))
    uv = vol.to_volume(p.position)[:, :2]
    r = p.radius[:, None] / vol.extent[:2]
    lo = np.clip(np.floor((uv - r) * 8), 0, 7).astype(int)
    hi = np.clip(np.floor((uv + r) * 8), 0, 7).astype(int)
    tiles = np.zeros((8, 8), bool)
    for (x0, y0), (x1, y1) in zip(lo, hi):
        tiles[y0:y1 + 1, x0:x1 + 1] = True
    assert p.count == 8192
    assert tiles.sum() <= 16  # at most a quarter of the 8x8 coverage tiles hold a particle
