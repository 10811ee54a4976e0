"""The defaults a run decides (app/bench/defaults.py), from hand-made results (no GPU): the
fastest variant at equal output replaces the default only when it is faster beyond the default's
spread, and the particle path is the fastest within issue 16's error bar."""
from __future__ import annotations

import copy

import pytest
from bench_hand_made import FRAME_REST, PATH_ERROR, PATH_MS, SCREEN_COMPUTE_MS, hand_made_run

from app.bench.configs import GROUP_SHAPES
from app.bench.defaults import current_defaults, decisions, defaults_table
from app.bench.lookup import talk_ssao
from app.bench.stats import percentiles
from app.bench.targets import check_targets


@pytest.fixture(scope="module")
def run():
    return hand_made_run()


def _by_key(doc, defaults=None):
    return {key: d for key, _, d in decisions(doc, defaults)}


def _set_ao(cfg, samples):
    cfg["scopes"]["ssao.ao"] = percentiles(samples)


def test_particle_path_is_the_fastest_frame_within_2_over_255(run):
    rest = sum(v[0] for v in FRAME_REST.values())
    frame = {path: rest + sum(v[0] for v in steps.values()) for path, steps in PATH_MS.items()}
    allowed = {p: ms for p, ms in frame.items() if PATH_ERROR[p] <= 2.0}
    fastest = min(allowed, key=allowed.get)
    assert fastest == ("half", "tiled") and frame[("quarter", "raster")] < frame[fastest]  # quarter: too far off
    d = _by_key(run)["particle path"]
    assert d["pick"] == "resolution=half edge_refine=True blend=tiled expand=geometry fetch=pixel", d
    assert d["pick_ms"] == pytest.approx(frame[fastest]) and d["default_ms"] == pytest.approx(frame[("full", "raster")])
    assert d["default"] == "resolution=full blend=raster expand=geometry fetch=pixel"  # edge_refine: half/quarter only
    assert "**change to resolution=half" in "\n".join(defaults_table(run))
    # the frame with the screen passes on compute is faster still, but it answers the screen suite's
    # question, not this one; the whole-frame target does take it
    screen = sum(v[0] for v in {**FRAME_REST, **SCREEN_COMPUTE_MS}.values()) + frame[("full", "tiled")] - rest
    assert screen < frame[fastest]
    whole = next(t for t in check_targets(run) if t["target"].startswith("Whole frame, 8K"))
    assert whole["measured"] == pytest.approx(screen)


def test_a_tuned_shape_changes_only_beyond_the_defaults_spread(run):
    doc = copy.deepcopy(run)
    default = talk_ssao(doc, (2560, 1600), 4, "compute", group_shape="8x8")  # the swept row of TUNED_GROUP_SHAPE[4]
    for shape in GROUP_SHAPES:
        _set_ao(talk_ssao(doc, (2560, 1600), 4, "compute", group_shape=shape), [0.30] * 5)
    _set_ao(default, [0.20, 0.20, 0.21, 0.22, 0.22])  # p10 0.20
    _set_ao(talk_ssao(doc, (2560, 1600), 4, "compute", group_shape="16x8"), [0.15] * 5)
    _set_ao(talk_ssao(doc, (2560, 1600), 4, "compute", group_shape="32x2"), [0.205] * 5)  # inside the spread
    d = _by_key(doc)["TUNED_GROUP_SHAPE[4]"]
    assert (d["pick"], d["default"]) == ("16x8", "8x8") and d["pick_ms"] == pytest.approx(0.15)
    _set_ao(talk_ssao(doc, (2560, 1600), 4, "compute", group_shape="16x8"), [0.30] * 5)
    d = _by_key(doc)["TUNED_GROUP_SHAPE[4]"]
    assert d["pick"] == "8x8" and d["pick_ms"] == pytest.approx(0.21), d  # 32x2's 0.205 is not below the p10


def test_ssao_path_follows_the_faster_total(run):
    doc = copy.deepcopy(run)
    assert _by_key(doc)["ssao.path"]["pick"] == "compute"  # hand-made: compute AO 10x faster
    defaults = {**current_defaults(), "ssao.path": "raster"}
    assert _by_key(doc, defaults)["ssao.path"]["pick"] == "compute"
    for path in ("raster", "compute"):  # make the raster path the faster one
        cfg = talk_ssao(doc, (1920, 1200), 4, path)
        cfg["totals"]["ssao.total"] = percentiles([0.05 if path == "raster" else 0.5] * 5)
    assert _by_key(doc)["ssao.path"]["pick"] == "raster"


def _screen_row(path, group, composite_ms, output_ms, value, ulp, gbuffer="fragment", geometry_ms=1.0):
    stats = lambda ms: percentiles([ms] * 5)
    return {"suite": "screen", "settings": {"render.size": [1920, 1080], "render.composite_path": path,
                                            "render.output_path": path, "render.gbuffer_path": gbuffer,
                                            "render.screen_group_shape": group},
            "scopes": {"composite": stats(composite_ms), "output": stats(output_ms), "geometry": stats(geometry_ms)},
            "totals": {}, "accuracy": {"value": value, "hdr_identical": ulp == 0, "hdr_max_ulp": ulp}}


def test_screen_paths_pick_per_pass_at_equal_output_only(run):
    doc = copy.deepcopy(run)
    doc["configs"] += [_screen_row("fragment", "8x8", 0.90, 0.20, None, None),
                       _screen_row("compute", "8x8", 0.30, 0.25, 0.0, 0.0),
                       _screen_row("compute", "16x8", 0.35, 0.22, 1.0, 1.0),
                       _screen_row("compute", "16x16", 0.10, 0.05, 3.0, 9.0)]  # fastest, another image: never
    d = _by_key(doc)
    assert d["render.composite_path"]["pick"] == "compute" and d["render.composite_path"]["pick_ms"] == pytest.approx(0.30)
    assert d["render.output_path"]["pick"] == "fragment"  # 0.22 compute is not faster than 0.20
    assert d["render.screen_group_shape"]["pick"] == "8x8"  # 0.55 beats 16x8's 0.57 over both passes
    assert d["render.gbuffer_path"]["pick"] == "fragment"  # no G-buffer compute row
    doc["configs"] += [_screen_row("fragment", "16x16", 0.90, 0.20, 1.0, 14.0, gbuffer="compute", geometry_ms=0.3),
                       _screen_row("fragment", "8x8", 0.90, 0.20, 2.0, 0.0, gbuffer="compute", geometry_ms=0.1)]
    d = _by_key(doc)
    assert d["render.gbuffer_path"]["pick"] == "compute" and d["render.gbuffer_path"]["pick_ms"] == pytest.approx(0.3)
    assert d["render.composite_path"]["pick_ms"] == pytest.approx(0.30)  # the G-buffer rows time no composite


def test_nothing_measured_gives_no_table():
    empty = {"configs": [], "notes": []}
    assert defaults_table(empty) == []
    assert all(d["pick"] is None for *_, d in decisions(empty))


def test_map_accumulate_follows_the_faster_fom_total_on_the_dense_scene(run):
    doc = copy.deepcopy(run)
    rows = {c["settings"].get("psm.map_accumulate"): c for c in doc["configs"]
            if c["suite"] == "psm" and c["scene"] == "dense" and c["settings"]["psm.mode"] == "fom"
            and c["settings"]["fom.resolution"] == 256 and c["settings"]["fom.coefficients"] == 4
            and c["settings"]["fom.window"] == "none" and c["settings"]["particles.radius"] == 0.6}
    assert set(rows) == {"raster", "binned"}  # the sweep has both (app/bench/configs.py map_path_configs)
    rows["raster"]["totals"]["psm.total"] = percentiles([2.0, 2.1, 2.2])
    rows["binned"]["totals"]["psm.total"] = percentiles([0.3, 0.3, 0.31])
    d = _by_key(doc)["psm.map_accumulate"]
    assert (d["default"], d["pick"]) == ("raster", "binned") and d["pick_ms"] == pytest.approx(0.3)
    rows["binned"]["totals"]["psm.total"] = percentiles([2.05] * 3)  # not below the raster p10 (2.02)
    assert _by_key(doc)["psm.map_accumulate"]["pick"] == "raster"


def test_upsample_path_follows_the_faster_upsample_step(run):
    doc = copy.deepcopy(run)
    rows = {c["settings"].get("particles.upsample_path"): c for c in doc["configs"]
            if c["suite"] == "particles" and c["settings"]["particles.count"] == 8192
            and tuple(c["settings"]["render.size"]) == (1920, 1200) and c["settings"]["particles.resolution"] == "half"
            and c["settings"]["particles.edge_refine"] and c["settings"]["particles.blend"] == "raster"
            and c["settings"]["particles.expand"] == "geometry" and c["settings"]["psm.fetch"] == "pixel"}
    assert set(rows) == {"fragment", "compute"}  # the sweep has both (app/bench/configs.py UPSAMPLE_COMPUTE)
    assert _by_key(doc)["particles.upsample_path"]["pick"] is None  # hand-made rows time no upsample
    rows["fragment"]["scopes"]["particles.upsample"] = percentiles([0.5, 0.52, 0.55])
    rows["compute"]["scopes"]["particles.upsample"] = percentiles([0.05] * 3)
    d = _by_key(doc)["particles.upsample_path"]
    assert (d["default"], d["pick"]) == ("fragment", "compute") and d["pick_ms"] == pytest.approx(0.05)
    rows["compute"]["scopes"]["particles.upsample"] = percentiles([0.51] * 3)  # not below the fragment p10 (0.504)
    assert _by_key(doc)["particles.upsample_path"]["pick"] == "fragment"
