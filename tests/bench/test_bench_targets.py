"""app/bench/targets.py over the full sweep's own configurations with hand-made timings
(tests/bench/bench_hand_made.py): each target finds its configurations and judges them."""
from __future__ import annotations

import pytest
from bench_hand_made import FRAME_REST, PATH_MS, SCREEN_COMPUTE_MS, hand_made_run

from app.bench.targets import check_targets


def test_targets_from_the_full_sweep_configurations():
    doc = hand_made_run()
    assert all(row["measured"] is not None for row in doc["targets"]), [r["target"] for r in doc["targets"] if r["measured"] is None]
    demo_row = next(c for c in doc["configs"] if c["scene"] == "demo" and c["settings"]["particles.count"] is None)
    demo = next(r for r in doc["targets"] if r["target"].startswith("The frame a user gets (demo scene, every"))
    assert demo["measured"] == pytest.approx(demo_row["totals"]["gpu.total"]["median_ms"] + 0.1)  # its outer time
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
    particles = next(r for r in doc["targets"] if r["target"].startswith("GPU particle bounds"))
    assert particles["measured"] == pytest.approx(0.04 + 0.01 + 0.2) and particles["met"]
    compute_ratio = next(r for r in doc["targets"] if r["target"].startswith("SSAO compute 2560x1600:"))
    assert compute_ratio["measured"] == pytest.approx((0.3 * 16 / 9) / (0.1 * 16 / 9 + 0.02))


def test_target_baselines_quote_the_talk():
    """The baselines are the talk's figures (GTX 680; speed-ups as the talk rounds them)."""
    by_name = {r["target"]: r["baseline"] for r in hand_made_run()["targets"]}
    off = by_name["PSM 256³ 8K large particles, coverage off: clear + voxelize + propagate"]
    on = by_name["PSM 256³ 8K large particles, coverage on: clear + voxelize + propagate"]
    assert off.startswith("talk GTX 680: 0.58 ms;") and on.startswith("talk GTX 680: 0.50 ms;")
    sparse = next(b for t, b in by_name.items() if t.startswith("coverage: propagation speed-up"))
    assert sparse.startswith(f"talk: {0.33 / 0.23:.2f}x;")  # the slide's 43%
    raster = [b for t, b in by_name.items() if t.startswith("SSAO raster")]
    assert raster[0].startswith("talk: 2.0x;") and raster[1].startswith("talk: 2.9x;")
    assert "prototype" not in " ".join(by_name.values())  # no figure without a source in the repo


def test_whole_frame_targets_take_the_fastest_path_within_the_error_limit():
    """Issue 16: the fastest frame is the full-res tiled one with the screen passes on compute; without
    those rows the quarter-res path is fastest but at 3/255 over the 2/255 limit, so each
    whole-frame target is judged on half-res tiled (0.75 ms of drawing, 1.6/255); issue 12's
    frame without the draw is the full-res row's frame less its draw."""
    doc = hand_made_run()
    by_name = {r["target"]: r for r in doc["targets"]}
    tiled = sum(v[0] for v in PATH_MS[("full", "tiled")].values())
    screen = sum(v[0] for v in {**FRAME_REST, **SCREEN_COMPUTE_MS}.values()) + tiled
    for load in ("8K particles r=0.6", "1M particles r=0.05"):  # the full-res tiled row with the screen passes on compute
        r = by_name[f"Whole frame, {load} at 1920x1080: fastest path at mean error <= 2/255"]
        assert r["measured"] == pytest.approx(screen) and "full-res tiled screen-compute-8x8" in r["config"], r
    doc["configs"] = [c for c in doc["configs"] if "screen-compute" not in c["label"]]
    by_name = {r["target"]: r for r in check_targets(doc)}
    rest = sum(v[0] for v in FRAME_REST.values())
    half_tiled = sum(v[0] for v in PATH_MS[("half", "tiled")].values())
    for load in ("8K particles r=0.6", "1M particles r=0.05"):
        r = by_name[f"Whole frame, {load} at 1920x1080: fastest path at mean error <= 2/255"]
        assert r["measured"] == pytest.approx(rest + half_tiled) and r["met"], r
        assert "half-res edge-refine tiled" in r["config"]
        assert f"full-res raster draw here: {rest + 2.0:.3f} ms" in r["baseline"]
    r = by_name["Whole frame without the particle draw, 1M particles r=0.05 at 1920x1080 (PSM 256³, SSAO 4x4 compute)"]
    assert r["measured"] == pytest.approx(rest) and r["met"] is (rest <= 1.5)
    assert "full-res" in r["config"] and "tiled" not in r["config"]


def test_particle_path_targets_skip_rows_without_a_measured_error():
    """The particles suite's hand-made rows carry no particle error (an rmse metric): only the
    full-res raster draw (the reference, error 0) can be judged, at its 1.0 ms."""
    by_name = {r["target"]: r for r in hand_made_run()["targets"]}
    r = by_name["Particles, 8K particles r=0.6 at 1920x1200: fastest path at mean error <= 2/255 (its drawing steps)"]
    assert r["measured"] == pytest.approx(1.0) and r["met"] and "full-res" in r["config"]
    r = by_name["Particles, 1M particles r=0.05 at 1920x1080: fastest path at mean error <= 2/255 (its drawing steps)"]
    assert r["measured"] == pytest.approx(1.0) and r["met"]


def test_a_vertex_quads_row_is_a_candidate_not_the_reference():
    """particles.expand=vertex draws full-res raster too, but the baseline of a particle-path
    target is the geometry-shader draw; the vertex row competes with its own measured error."""
    from app.bench.frame_suite import frame_targets

    for error, want in ((0.5, 0.4), (3.0, 1.0)):  # within 2/255 it wins; over it, the geometry draw does
        doc = hand_made_run()
        rows = [c for c in doc["configs"] if c["suite"] == "particles" and c["settings"]["particles.count"] == 8192
                and c["settings"]["render.size"] == [1920, 1200] and c["settings"]["particles.resolution"] == "full"
                and c["settings"]["particles.blend"] == "raster"]
        assert {c["settings"]["particles.expand"] for c in rows} == {"geometry", "vertex"}
        for c in rows:  # the geometry draw 1.0 ms, the vertex one 0.4 ms
            vertex = c["settings"]["particles.expand"] == "vertex"
            c["totals"]["particles.path"] = {"median_ms": 0.4 if vertex else 1.0, "p10_ms": 0, "p90_ms": 0, "n": 5}
            if vertex:
                c["accuracy"] = {"metric": "particles_mean_abs_255", "value": error, "note": ""}
        row = next(t for t in frame_targets(doc) if t["target"].startswith("Particles, 8K"))
        assert row["measured"] == pytest.approx(want), (error, row)
        assert ("vertex-quads" in row["config"]) is (want == 0.4)
        assert "full-res raster draw here: 1.000 ms" in row["baseline"]
