"""app/bench/stats.py: the Pareto front, percentiles and per-frame sums on hand-made numbers."""
from __future__ import annotations

from app.bench.stats import frame_sums, pareto_front, percentiles


def test_pareto_front_on_hand_made_points():
    pts = [(1.0, 0.5), (2.0, 0.2), (1.5, 0.6), (3.0, 0.2), (4.0, 0.05), (0.5, 0.9), (2.5, 0.1), (None, 0.0), (0.4, None)]
    assert pareto_front(pts) == [5, 0, 1, 6, 4]
    assert pareto_front([]) == []
    assert pareto_front([(1.0, 1.0), (1.0, 1.0)]) == [0]
    assert pareto_front([(2.0, 1.0), (1.0, 1.0)]) == [1]


def test_percentiles_and_frame_sums():
    p = percentiles(range(101))
    assert (p["p10_ms"], p["median_ms"], p["p90_ms"], p["n"]) == (10.0, 50.0, 90.0, 101)
    assert percentiles([])["median_ms"] is None
    sums = frame_sums({"a": [1, 2, 3], "b": [10, 20], "c": []}, ["a", "b", "c"])
    assert sums == [12.0, 23.0]  # aligned at the last frame
