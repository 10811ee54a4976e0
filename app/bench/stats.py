"""Statistics of timings: percentiles of a scope's samples, per-frame sums of scopes, and the
Pareto front of (cost, error) points."""
from __future__ import annotations

import math

import numpy as np


def percentiles(samples) -> dict:
    """median, p10, p90 (ms) of ``samples``; None when there are none."""
    xs = np.asarray(list(samples), np.float64)
    xs = xs[np.isfinite(xs)]
    if xs.size == 0:
        return {"median_ms": None, "p10_ms": None, "p90_ms": None, "n": 0}
    p10, med, p90 = np.percentile(xs, [10, 50, 90])
    return {"median_ms": float(med), "p10_ms": float(p10), "p90_ms": float(p90), "n": int(xs.size)}


def frame_sums(samples: dict, names) -> list:
    """Per frame, the sum of the named scopes. Series are aligned at their ends (the last timed
    frame is in every one); llvmpipe drops invalid results, so lengths may differ there."""
    series = [np.asarray(samples[n], np.float64) for n in names if len(samples.get(n, ()))]
    if not series:
        return []
    n = min(len(s) for s in series)
    return [float(x) for x in np.sum([s[len(s) - n:] for s in series], axis=0)]


def pareto_front(points) -> list[int]:
    """Indices of the points (cost, error) that no other point beats in both (lower is better),
    ordered by cost. Points with a None or non-finite coordinate are ignored. Of equal points,
    the first is kept."""
    pts = [(i, float(c), float(e)) for i, (c, e) in enumerate(points)
           if c is not None and e is not None and math.isfinite(c) and math.isfinite(e)]
    pts.sort(key=lambda p: (p[1], p[2], p[0]))
    front, best_error = [], math.inf
    for i, c, e in pts:
        if e < best_error:
            front.append(i)
            best_error = e
    return front
