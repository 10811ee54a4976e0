"""The screen suite's sweep and its table (issue 16 item 4): every size with the fragment path
and the compute path in every work-group shape, and the "fastest at equal output" line that
decides the defaults, from hand-made rows (no GPU)."""
from __future__ import annotations

from app.bench.configs import SCREEN_SIZES, label_of, screen_configs
from app.bench.screen import fastest_lines
from app.settings import SCHEMA_BY_KEY


def test_full_sweep_is_every_size_by_fragment_and_each_compute_shape_per_group():
    configs = screen_configs(quick=False)
    shapes = SCHEMA_BY_KEY["render.screen_group_shape"].choices
    seen = {(c.values["render.size"], c.values["render.gbuffer_path"], c.values["render.composite_path"],
             c.values["render.output_path"], c.values["render.screen_group_shape"]) for c in configs}
    want = {(size, "fragment", "fragment", "fragment", "8x8") for size in SCREEN_SIZES}
    want |= {(size, "fragment", "compute", "compute", g) for size in SCREEN_SIZES for g in shapes}
    want |= {(size, "compute", "fragment", "fragment", g) for size in SCREEN_SIZES for g in shapes}
    assert seen == want and len(configs) == len(want)
    assert {(1920, 1080), (2560, 1600)} == set(SCREEN_SIZES)
    labels = [label_of(c.values, "screen", c.scene) for c in configs]
    assert len(set(labels)) == len(labels)
    assert "2560x1600 gbuffer-fragment composite-compute output-compute group-16x8" in labels
    assert "1920x1080 gbuffer-compute composite-fragment output-fragment group-8x8" in labels


def _row(path, group, composite_ms, output_ms, value, identical, gbuffer="fragment", geometry_ms=1.0):
    stats = lambda ms: {"median_ms": ms, "p10_ms": ms, "p90_ms": ms, "n": 5}
    return {"suite": "screen", "settings": {"render.size": [1920, 1080], "render.composite_path": path,
                                            "render.output_path": path, "render.gbuffer_path": gbuffer,
                                            "render.screen_group_shape": group},
            "scopes": {"composite": stats(composite_ms), "output": stats(output_ms), "geometry": stats(geometry_ms)},
            "totals": {}, "accuracy": {"value": value, "hdr_identical": identical}}


def test_fastest_path_is_the_quickest_with_equal_output():
    rows = [_row("fragment", "8x8", 0.90, 0.20, None, None),
            _row("compute", "8x8", 0.30, 0.25, 0.0, True),
            _row("compute", "16x16", 0.10, 0.05, 1.0, False)]  # faster, but not the same image: never chosen
    geometry, composite, output = fastest_lines(rows)
    assert "geometry" in geometry and "**fragment** 1.000 ms" in geometry  # no G-buffer compute row: fragment
    assert "composite" in composite and "**compute 8x8** 0.300 ms (fragment 0.900 ms)" in composite
    assert "output" in output and "**fragment** 0.200 ms (fragment 0.200 ms)" in output


def test_equal_output_allows_one_step_of_each_and_no_more():
    from app.bench.screen import equal_output
    one_off = _row("compute", "8x8", 0.3, 0.2, 1.0, False)
    one_off["accuracy"]["hdr_max_ulp"] = 1.0
    assert equal_output(one_off)
    for value, ulp in ((2.0, 0.0), (0.0, 2.0), (0.0, None), (None, 0.0)):
        row = _row("compute", "8x8", 0.3, 0.2, value, False)
        row["accuracy"]["hdr_max_ulp"] = ulp
        assert not equal_output(row), (value, ulp)
    assert equal_output(_row("compute", "8x8", 0.3, 0.2, 0.0, True))  # a row from before hdr_max_ulp: bit-identical
    assert not equal_output(_row("compute", "8x8", 0.3, 0.2, 0.0, False))


def test_the_gbuffer_compute_path_is_judged_by_its_final_image_and_timed_apart():
    """Its HDR may move by some float16 steps (interpolated against intersected positions): only
    the 8-bit image bounds it. Its rows time the G-buffer; the composite and output rows theirs."""
    from app.bench.screen import equal_output
    many_ulps = _row("fragment", "16x8", 0.9, 0.2, 1.0, False, gbuffer="compute", geometry_ms=0.2)
    many_ulps["accuracy"]["hdr_max_ulp"] = 12.0
    assert equal_output(many_ulps)
    two_steps = _row("fragment", "16x8", 0.9, 0.2, 2.0, False, gbuffer="compute", geometry_ms=0.1)
    two_steps["accuracy"]["hdr_max_ulp"] = 0.0
    assert not equal_output(two_steps)
    rows = [_row("fragment", "8x8", 0.90, 0.20, None, None), many_ulps, two_steps,
            # composite and output on compute over a compute G-buffer: no row of the sweep; never read
            _row("compute", "8x8", 0.01, 0.01, 0.0, True, gbuffer="compute", geometry_ms=0.01)]
    geometry, composite, output = fastest_lines(rows)
    assert "**compute 16x8** 0.200 ms (fragment 1.000 ms)" in geometry
    assert "**fragment** 0.900 ms" in composite and "**fragment** 0.200 ms" in output


def test_float16_ulp_distance_counts_steps_across_zero_and_refuses_nan():
    import numpy as np
    from app.bench.screen import float16_ulp_distance
    def bits(*v):
        return np.array(v, np.float16).view(np.uint16)
    one = np.float16(1.0)
    assert float16_ulp_distance(bits(1.0), bits(1.0)) == 0
    assert float16_ulp_distance(bits(1.0), bits(np.nextafter(one, np.float16(2)))) == 1
    smallest = np.float16(2.0 ** -24)  # the smallest subnormal: -s, -0/+0, s are 2 steps apart end to end
    assert float16_ulp_distance(bits(-smallest), bits(smallest)) == 2
    assert float16_ulp_distance(bits(0.0), bits(-0.0)) == 0
    assert float16_ulp_distance(bits(1.0, 2.0), bits(1.0, 2.0 + 2 * 2.0 ** -9)) == 2  # 2^-9 is one step at 2..4
    assert float16_ulp_distance(bits(np.nan), bits(1.0)) == float("inf")
