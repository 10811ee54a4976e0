"""psmlab bench end to end (app/bench/run.py through the CLI): the --quick smoke run on
llvmpipe (files, columns, ordered percentiles, real accuracy numbers) and the CLI's refusals.
No GPU time is ever asserted."""
from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import subprocess
import sys

import pytest

from app import ROOT
from app.bench.configs import SCREEN_PATH_KEYS
from app.bench.report import CSV_COLUMNS
from app.bench.screen import equal_output
from app.passes.particles_error import is_reference

# particles.expand = vertex against the geometry-shader quads, mean /255 over the covered pixels of
# the quick 97x61 row: measured 0 (tests/passes/test_particle_expand.py: 1/255 at 1 pixel at most)
VERTEX_QUADS_MEAN_255 = 0.01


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
    assert {c["suite"] for c in doc["configs"]} == {"psm", "ssao", "particles", "screen", "frame"}
    assert doc["cpu"] and doc["bandwidth"]
    assert {(tuple(r["size"]), r["pattern"]) for r in doc["texture_rate"]} == {((128, 80), "coherent"), ((128, 80), "scattered")}
    assert {(tuple(r["size"]), r["pattern"]) for r in doc["blend_rate"]} == {((97, 61), "fullscreen"), ((97, 61), "quads")}
    assert all(r["samples_passed"] == r["pixels"] for r in doc["blend_rate"])
    assert {(tuple(r["size"]), r["pattern"]) for r in doc["atomic_rate"]} == {((64, 64, 8), "boxes"), ((64, 64, 8), "scattered")}
    # every PSM configuration's splats counted; the voxelizations share the footprint, so the
    # same scene and grid give the same count whichever of them ran
    by_grid = {}
    for c in doc["configs"]:
        if c["suite"] == "psm" and c["settings"]["psm.mode"] == "psm" and c.get("scopes"):
            assert c["splats"]["accumulator_adds"] > 0 and c["splats"]["particles"] > 0, c["label"]
            key = (c["scene"], c["settings"]["psm.resolution"], c["settings"]["psm.depth"], c["settings"]["particles.count"],
                   c["settings"]["particles.radius"])
            by_grid.setdefault(key, set()).add((c["splats"]["accumulator_adds"], c["splats"]["particles"]))
    assert by_grid and all(len(v) == 1 for v in by_grid.values()), by_grid
    # one counted frame per configuration: the raster particle draws blended fragments, the
    # compute tiled blend none (it has no raster step of that name)
    drawn = [c for c in doc["configs"] if c["suite"] == "particles" and c.get("scopes")]
    for c in drawn:
        raster = c["settings"]["particles.blend"] == "raster"
        assert (c["samples"].get("particles.draw", 0) > 0) == raster, c["label"]
    assert "configurations" in proc.stderr and "bench [" in proc.stderr  # the count and the progress bar
    with open(out / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == CSV_COLUMNS
        rows = list(reader)
    assert {r["suite"] for r in rows} == {"psm", "ssao", "particles", "screen", "frame", "cpu", "bandwidth", "texture_rate",
                                          "blend_rate", "atomic_rate"}
    timed = [r for r in rows if r["median_ms"]]
    assert timed
    for r in timed:
        assert float(r["p10_ms"]) <= float(r["median_ms"]) <= float(r["p90_ms"]), r
    tables = (out / "tables.md").read_text()
    assert "0.58" in tables and "3.47" in tables and doc["device"]["renderer"] in tables
    assert "cache model not fitted" in tables and "model 4x4" not in tables  # the quick sweep: too few AO steps
    assert "cpu.frame" in {r["scope"] for r in rows}
    assert "Texture-rate probe" in tables and "% of probe" in tables
    assert "Atomics probe" in tables and "PSM voxelization by its splats" in tables and "% of boxes probe" in tables
    assert "Blend-rate probe" in tables and "Raster steps by samples passed" in tables
    assert "Particles on the GPU" in tables
    # issue 16: every particle path beside the full-res raster draw, the tiled ones with their bins' memory
    paths = tables.split("## Particle paths against the full-res raster draw")[1].split("\n## ")[0]
    tiled = [line for line in paths.splitlines() if line.startswith("| ") and " tiled |" in line]
    assert len(tiled) == 3 and all(float(line.split("|")[9]) > 0 for line in tiled), paths
    # particles.expand = vertex: the full-res raster row's twin, its error against the geometry-shader quads
    vertex = [line for line in paths.splitlines() if line.startswith("| ") and " full-res vertex-quads |" in line]
    assert len(vertex) == 1 and float(vertex[0].split("|")[10]) <= VERTEX_QUADS_MEAN_255, paths
    assert "Full-screen passes by path" in tables and "fastest at equal output" in tables
    frame = tables.split("## Whole frame by particle path (frame suite)")[1].split("\n## ")[0]
    assert "pipelined ms" in frame and "alone ms" in frame and "| geometry |" in frame, frame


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
            if s["psm.mode"] in ("external", "fom", "moments"):  # one step each
                want = {f"psm.{s['psm.mode']}"}
            elif s["psm.voxelize"] == "raster":
                want = {"psm.clear", "psm.voxelize", "psm.propagate"}
            elif s["psm.voxelize"] == "binned":  # binning, then voxelize and propagate fused
                want = {"psm.bin", "psm.voxelize_propagate"}
                assert not {"psm.clear", "psm.voxelize", "psm.propagate"} & set(c["scopes"])
            else:  # the compute voxelization's clear is folded into its propagation
                want = {"psm.voxelize", "psm.propagate"}
                assert "psm.clear" not in c["scopes"]
            assert want <= set(c["scopes"])
            assert "psm.total" in c["totals"]
        elif c["suite"] == "particles":  # the GPU steps of issue 12, each its own timed step
            assert {"particles.bounds", "particles.fit", "particles.sort"} <= set(c["scopes"])
            tiled = s["particles.blend"] == "tiled"  # the compute tiled blend's two steps replace the draw
            assert ({"particles.bin", "particles.blend"} if tiled else {"particles.draw"}) <= set(c["scopes"])
            assert c["totals"]["particles.steps"]["n"]
            if s["particles.resolution"] != "full":  # issue 16: each off-screen step timed
                steps = {"particles.downsample_depth", "particles.upsample"}
                assert steps | ({"particles.edge_refine"} if s["particles.edge_refine"] else set()) <= set(c["scopes"])
        elif c["suite"] == "screen":  # issue 16 item 4: both full-screen passes timed on each path
            assert {"composite", "output"} <= set(c["scopes"])
        elif c["suite"] == "frame":  # the whole frame, each pass also timed alone
            assert {"geometry", "psm.voxelize", "ssao.ao", "composite", "output", "particles.sort"} <= set(c["scopes"])
            assert set(c["scopes_serialized"]) == set(c["scopes"])
            # (a scope of no sample in either, e.g. the shadow map: drawn once, when the light moves)
            assert {k for k, v in c["scopes_serialized"].items() if v["n"]} == {k for k, v in c["scopes"].items() if v["n"]}
            for total in ("gpu.total", "frame.without_draw", "particles.path"):
                assert c["totals"][total]["n"], total
            # not a speed claim: per frame, the sum over a subset of the same scopes (no GPU time asserted)
            assert c["totals"]["frame.without_draw"]["median_ms"] <= c["totals"]["gpu.total"]["median_ms"]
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
        if c["suite"] in ("particles", "frame") and not is_reference(c["settings"]):
            # off-screen, tiled or vertex-pulled particles against the full-res raster draw of the same frame (1/255)
            assert acc["metric"] == "particles_mean_abs_255" and 0 <= acc["value"] < 12 and acc["pixels"] > 0, acc  # 97x61: 25x16 at quarter
            if c["settings"]["particles.resolution"] == "full" and c["settings"]["particles.blend"] == "tiled":
                assert acc["value"] < 0.6 and acc["p99"] <= 2, acc  # the tiled blend: rounding only
            elif c["settings"]["psm.fetch"] in ("particle", "vertex"):  # the shadow's variation across a particle
                assert 0 <= acc["value"] < 12, acc
            elif c["settings"]["particles.resolution"] == "full":  # the vertex-pulled quads: the same triangles
                assert c["settings"]["particles.expand"] == "vertex", c["settings"]
                assert acc["value"] <= VERTEX_QUADS_MEAN_255 and acc["p99"] <= 1, acc
            continue
        if c["suite"] in ("particles", "frame"):  # the GPU fit within a texel of the CPU's; the order numpy's
            assert abs(acc["value"]) < 1 and abs(acc["min"]) < 1 and acc["order_match"] > 0.99, acc
            continue
        if c["suite"] == "screen":  # a compute row against the fragment path: the same image
            fragment = all(c["settings"][k] == "fragment" for k in SCREEN_PATH_KEYS)
            if fragment:
                assert acc["value"] is None, acc
            elif c["settings"]["render.gbuffer_path"] == "compute":  # positions intersected, not interpolated
                assert acc["value"] <= 1 and acc["hdr_max_ulp"] is not None and equal_output(c), acc
            else:  # composite and output run one body on both paths: bit for bit on llvmpipe
                assert acc["value"] == 0 and acc["hdr_identical"] and acc["hdr_max_ulp"] == 0, acc
            continue
        if have[c["suite"]]:
            assert acc["value"] is not None and math.isfinite(acc["value"]) and acc["value"] >= 0, acc
        else:
            assert acc["value"] is None and "missing" in acc["note"]
    offscreen = [c["accuracy"]["value"] for c in doc["configs"] if c["settings"]["particles.resolution"] != "full"]
    assert offscreen and max(offscreen) > 0  # (quarter + edge refine re-draws every pixel of a 97x61 image)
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
        import numpy as np
        from PIL import Image

        for name in ("psm_pareto.png", "ssao_pareto.png"):
            img = np.asarray(Image.open(out / "plots" / name).convert("L"), np.float64)
            # a drawn figure: axes, labels and points, not a blank canvas
            assert min(img.shape) >= 200 and img.std() > 5 and (img < 128).mean() > 0.005, name


def test_bad_frames_is_a_user_error():
    from app.cli import main

    assert main(["bench", "--frames", "0", "--quick"]) == 2
    assert main(["bench", "--set", "psm.resolution=7", "--quick"]) == 2


def test_an_interrupted_cpu_suite_keeps_the_counts_it_measured(ctx, monkeypatch):
    """A SIGTERM (KeyboardInterrupt in the bench) during the second particle count keeps the
    first count's row, as the GPU suites keep theirs (issue 12)."""
    import argparse
    import io

    from app import DEFAULT_SCENE
    from app.bench import configs, cpu_profile, run

    real = cpu_profile.measure_cpu
    calls = []

    def measure_then_stop(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(cpu_profile, "measure_cpu", measure_then_stop)
    for module in (run, configs):  # what runs and what the progress counts
        monkeypatch.setattr(module, "cpu_counts", lambda quick: (512, 1024, 2048))
    args = argparse.Namespace(scene=str(DEFAULT_SCENE), preset=None, assignments=[], time=None, size=None, quick=True)
    doc = run.run_bench(ctx, args, ("cpu",), quick=True, frames=1, warmup=0, stream=io.StringIO())
    assert [row["particles"] for row in doc["cpu"]] == [512]
    assert doc["interrupted"].startswith("interrupted after 1 of 3 steps")


class _NoGpu:
    def release(self):
        pass


@pytest.fixture
def measured(monkeypatch):
    """Stands in for the GPU and the measurement: records each run_bench call, then fails as a
    measurement can (a GPU refusal); no EGL context is made inside the test session."""
    from app.bench import run
    from app.errors import GpuError
    from app.gpu import context

    calls = []

    def fail(*a, **k):
        calls.append(a)
        raise GpuError("the GPU refused a configuration")

    monkeypatch.setattr(context, "create_headless_context", lambda: _NoGpu())
    monkeypatch.setattr(run, "run_bench", fail)
    return calls


@pytest.mark.parametrize("place", ["under_a_file", "proc", "plots_dir_under_a_file"])
def test_an_unwritable_out_is_refused_before_anything_is_measured(tmp_path, capsys, measured, place):
    """--out /proc/x failed with "cannot write" after the whole measurement (an hour on the GPU)."""
    from app.cli import main

    blocker = tmp_path / "ok.png"
    blocker.write_bytes(b"an image")
    out, extra, reason = tmp_path / "new" / "out", [], f"{blocker} is not a directory"
    if place == "under_a_file":
        out = blocker / "out"
    elif place == "proc":
        out, reason = "/proc/psmlab_bench_out", "cannot write /proc/psmlab_bench_out: "
    else:
        extra = ["--plots-dir", str(blocker / "plots")]
    assert main(["bench", "--quick", "--suite", "cpu", "--out", str(out), *extra]) == 2
    assert measured == []
    err = capsys.readouterr().err
    assert err.startswith("psmlab: error: cannot write ") and reason in err and "Traceback" not in err, err
    assert blocker.read_bytes() == b"an image"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.png"]  # the folders the check made: removed


def test_a_failed_measurement_leaves_no_empty_out_folder(tmp_path, capsys, measured):
    from app.cli import main

    assert main(["bench", "--quick", "--suite", "cpu", "--out", str(tmp_path / "new" / "out")]) == 2
    assert len(measured) == 1 and "the GPU refused a configuration" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_an_existing_out_folder_is_kept_when_the_measurement_fails(tmp_path, measured):
    from app.cli import main

    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "results.json").write_text("{}")
    assert main(["bench", "--quick", "--suite", "cpu", "--out", str(tmp_path / "out")]) == 2
    assert len(measured) == 1 and (tmp_path / "out" / "results.json").read_text() == "{}"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["results.json"]  # no write-check file left
