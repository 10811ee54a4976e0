"""The extremes table (app/shadows/extremes.py, ``psmlab accuracy --suite extremes``): its rows
against numbers computed here from the exact reference alone."""
import numpy as np
import pytest

from app.reference.transmittance import reference_points, reference_transmittance
from app.scene import light_direction, particles_at, scene_settings
from app.shadows.extremes import EXTREME_RUNS, EXTREMES, extremes_table, format_extremes_table
from shadow_frames import park_framebuffer  # noqa: F401 (fixture)


def test_faint_particles_on_the_talks_path_are_the_whole_error(ctx, default_scene):
    runs = [r for r in EXTREME_RUNS if r[0] in ("psm 64³ rgba8 raster (the talk's)", "psm 64³ rgba8 compute")]
    base = scene_settings(default_scene)
    base.update({"particles.count": 2048})
    rows = extremes_table(default_scene, base, runs=runs, extremes={"faint": EXTREMES["faint"]}, n_cloud=256, ctx=ctx)
    by = {r["label"]: r for r in rows}
    # The talk's RGBA8 blending rounds every factor to 1: its error is 1 - T_ref, computed here.
    s = base.copy()
    s.update(EXTREMES["faint"])
    p, light = particles_at(default_scene, s), light_direction(default_scene, s)
    ps = reference_points(default_scene, p, light, n_cloud=256, grid=2)
    t_ref = reference_transmittance(p.position, p.radius, p.alpha, light, ps.points[ps.subset == "cloud"])
    raster = by["psm 64³ rgba8 raster (the talk's)"]
    assert raster["rmse"] == pytest.approx(np.sqrt(np.mean((1.0 - t_ref) ** 2)), abs=1e-6)
    assert raster["max"] > 0.01 and by["psm 64³ rgba8 compute"]["rmse"] < raster["rmse"] / 10
    assert all(r["finite"] for r in rows)
    table = format_extremes_table(rows)
    assert "| technique | faint |" in table and "psm 64³ rgba8 compute" in table


def test_the_technique_front_pivots_by_memory_with_the_thick_scenes_lit_points():
    from app.shadows.accuracy import format_technique_front

    rows = [{"scene": sc, "label": l, "memory_bytes": m << 20, "cloud_rmse": e + k, "cloud_lit_dark": d}
            for k, sc in enumerate(("dense", "thick"))
            for l, m, e, d in (("b big", 3, 0.1, 0.5), ("a small", 1, 0.2, 0.0), ("a small binned", 2, 0.3, 0.0))]
    table = format_technique_front(rows).splitlines()
    assert table[0] == "| technique | memory MiB | dense | thick | thick: lit, read dark |"
    assert table[2:] == ["| a small | 1.00 | 0.2000 | 1.2000 | 0.0% |", "| b big | 3.00 | 0.1000 | 1.1000 | 50.0% |"]
