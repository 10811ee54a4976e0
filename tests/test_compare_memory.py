"""The compare mode's planned particle-shadow memory (app/compare.py planned_memory_bytes,
issue 13): before anything is allocated it equals what a real frame's technique then holds
(frame.stats['psm.memory_bytes']) for every voxelization, psm.voxelize=binned's bins included,
and those bins are the bytes of the GL buffers the binned path allocated."""
from __future__ import annotations

import pytest

from conftest import small_settings
from app.compare import BudgetError, check_fits_beside, planned_memory_bytes
from app.shadows.psm.layout import PsmLayout
from app.shadows.technique import MIB


@pytest.mark.parametrize("voxelize", ("binned", "compute", "raster"))
@pytest.mark.parametrize("count", (2048, 30_000))
def test_planned_memory_is_what_a_frame_holds(ctx, make_renderer, default_scene, voxelize, count):
    s = small_settings(default_scene, **{"psm.voxelize": voxelize, "particles.count": count, "render.size": (48, 32),
                                         "ssao.enabled": False})
    planned = planned_memory_bytes(s, default_scene)
    r = make_renderer(default_scene, s)
    frame = r.render()
    assert planned == frame.stats["psm.memory_bytes"]
    if voxelize == "binned":
        bins = r.pass_named("psm").technique.bins
        buffers = sum(b.size for b in (bins.counts, bins.offsets, bins.cursor, bins.entries))
        assert buffers > 0 and planned == PsmLayout.from_settings(s).memory_bytes() + buffers


def test_binned_bins_count_against_the_compare_budget(default_scene):
    """A binned B whose PSM alone fits the budget, but not with its bins, is refused."""
    b = small_settings(default_scene, **{"psm.voxelize": "binned", "psm.resolution": 256, "psm.depth": 64,
                                         "particles.count": 100_000})
    layout = PsmLayout.from_settings(b).memory_bytes()
    need = planned_memory_bytes(b, default_scene)
    budget_mb = -(-layout // MIB)  # the PSM alone fits
    assert need > budget_mb * MIB  # ... its bins do not (the case this test is about)
    with pytest.raises(BudgetError, match=rf"B's needs {need / MIB:.1f} MiB"):
        check_fits_beside(0, b, budget_mb, default_scene)
    check_fits_beside(0, b, -(-need // MIB), default_scene)  # room for the bins: taken


@pytest.mark.parametrize("mode, key", (("fom", "fom.resolution"), ("moments", "moments.resolution"),
                                       ("external", "psm.resolution")))
def test_every_technique_counts_against_the_compare_budget(default_scene, mode, key):
    """B's 2D map (1024^2: 4 to 68 MiB) is refused beside an A that leaves no room for it, and
    taken where it fits: the budget check knows every technique's memory, not only the PSM's."""
    b = small_settings(default_scene, **{"psm.mode": mode, key: 1024})
    need = planned_memory_bytes(b, default_scene)
    assert need >= 1024 * 1024
    with pytest.raises(BudgetError, match=rf"B's needs {need / MIB:.1f} MiB"):
        check_fits_beside(64 * MIB, b, 64, default_scene)
    check_fits_beside(0, b, -(-need // MIB), default_scene)


def test_the_readmes_memory_figures_are_the_default_scenes_planned_bytes(default_scene):
    """README.md quotes the default scene's compute and binned PSM memory at 256³ rgba8 (with the
    command that prints them); a change to either layout must change the text with it."""
    import re
    from pathlib import Path

    from app.settings import layered_settings

    text = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    quoted = re.search(r"\(([\d,]+) against ([\d,]+) bytes, `psmlab compare --a-set psm.voxelize=compute", text)
    assert quoted, "README.md no longer quotes the binned against the compute PSM memory"
    binned, compute = (int(g.replace(",", "")) for g in quoted.groups())
    planned = {v: planned_memory_bytes(layered_settings(default_scene.settings, assignments=[f"psm.voxelize={v}"]),
                                       default_scene) for v in ("binned", "compute")}
    assert (binned, compute) == (planned["binned"], planned["compute"])
