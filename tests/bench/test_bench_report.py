"""app/bench/report.py: tables.md quotes the talk beside the run, and write_results writes what
tables_markdown says (hand-made timings, tests/bench/bench_hand_made.py)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from bench_hand_made import hand_made_run

from app.bench.report import tables_markdown, write_results


def test_tables_quote_the_talk_beside_this_run(tmp_path):
    doc = hand_made_run()
    md = tables_markdown(doc)
    assert ("| total | 0.58 | 0.100 [0.100–0.100] | 0.070 [0.070–0.070] | 0.50 | 0.100 [0.100–0.100] "
            "| 0.070 [0.070–0.070] |") in md
    assert "| full-res jittered | 3.47 |" in md and "| full-res jittered | 9.25 |" in md
    assert "| 1920x1200 | 38% | 10.0% | — | 67% | 70.0% |" in md
    cpu = next(r for r in doc["targets"] if r["target"].startswith("CPU"))
    assert cpu["measured"] == pytest.approx(1.2) and cpu["met"] is False
    # six of the sweeps, and the demo frame (its hand-made passes sum past 2.5 ms)
    assert md.count("**missed**") == 7 and "hand-made" in md and "2013-03-25" in md
    # binned: 0.01 + 0.04 ms at 256³ (its targets met), and the write-once floor: 16 MiB at the
    # hand-made copy's 2684 GB/s is 0.00625 ms, 12.5% of 0.05 ms
    assert "bin 0.010 [0.010–0.010] + voxelize/propagate 0.040 [0.040–0.040] = 0.050 [0.050–0.050] ms" in md
    assert "| dense 256²x256 rgba8 binned-voxelize fetch-pixel | 16 | 0.0063 | 0.050 [0.050–0.050] | 12.5% |" in md
    written = write_results(doc, tmp_path, plots=importlib.util.find_spec("matplotlib") is not None)
    assert Path(written["tables"]).read_text() == md
    if importlib.util.find_spec("matplotlib") is not None:
        assert sorted(Path(p).name for p in written["plots"]) == [
            "psm_pareto.png", "psm_talk_bars.png", "ssao_pareto.png", "ssao_talk_bars.png",
            "techniques_pareto_ms.png"]  # hand-made rows have no memory: no techniques_pareto_memory.png


def test_tables_hold_every_figure_of_the_talks_tables():
    md = tables_markdown(hand_made_run())
    for row in ("| clear | 0.01 |", "| render (voxelize) | 0.23 |", "| propagation | 0.33 |"):
        assert row in md
    assert "| STEP 1: deinterleave | 0.12 |" in md and "| STEP 2: SSAO | 2.69 |" in md
    assert "| 4x4 total | 1.74 |" in md and "| 4x4 total | 3.14 |" in md
    assert f"| speed-up | {3.47 / 1.74:.1f}x |" in md and f"| speed-up | {9.25 / 3.14:.1f}x |" in md


def test_the_sort_is_set_against_its_bandwidth_floor():
    """80 bytes a particle at the copy probe's rate: at 1M particles and 2,000 GB/s the floor is
    0.04 ms, so a 0.2 ms sort runs at 20% of it; without a copy probe the column says nothing."""
    from app.bench.stats import percentiles
    from app.particles.sort import SORT_TRAFFIC_PER_PARTICLE

    assert SORT_TRAFFIC_PER_PARTICLE == 32 + 8 + 2 * (4 + 8 + 8)
    doc = hand_made_run()
    doc["bandwidth"] = [{"bytes_copied": 1 << 28, "median_ms": 1.0, "p10_ms": 1.0, "p90_ms": 1.0, "n": 3, "gb_per_s": 2000.0}]
    row = next(c for c in doc["configs"] if c["suite"] == "particles" and c["settings"]["particles.count"] == 1_000_000)
    row["scopes"]["particles.sort"] = percentiles([0.2] * 5)
    line = next(x for x in tables_markdown(doc).splitlines() if x.startswith("| 1000000 |"))
    assert line.rstrip(" |").endswith("0.0400 | 20.0%"), line
    doc["bandwidth"] = []
    line = next(x for x in tables_markdown(doc).splitlines() if x.startswith("| 1000000 |"))
    assert line.rstrip(" |").endswith("— | —"), line
