"""The atomics probe and PSM voxelization's atomic rate (tables.md): how close the compute
voxelization's integer atomics come to the rate at which this GPU adds into an r32ui image.

A PSM configuration's splats are counted after its timed frames (app/bench/measure.py:
``splats``, app/shadows/psm/compute.py ``count_splats``: the voxelization's own shader, counting
instead of adding), so its rate is adds / median ms of the step. psm.voxelize=compute issues one
global atomic add per splatted texel (and, with psm.coverage, an atomic OR per occupancy tile),
the probe's unit of work, so it is set beside the probe's "boxes" pattern (contiguous rows, as
the voxelization walks a disc) and its "scattered" one. The raster voxelization blends the same
texels and binned sums them in shared memory within a step that also propagates: their rates
are shown, not set against the probe.
"""
from __future__ import annotations

from app.bench.lookup import fmt, row, scope_ms, section, spread, table_head

VOXELIZE_STEPS = {"compute": "psm.voxelize", "raster": "psm.voxelize", "binned": "psm.voxelize_propagate"}


def probe_rate(doc: dict, pattern: str) -> float | None:
    """The fastest G atomics/s of the probe's ``pattern`` in this document."""
    rates = [r["g_atomics_per_s"] for r in doc.get("atomic_rate") or [] if r["pattern"] == pattern and r.get("g_atomics_per_s")]
    return max(rates) if rates else None


def voxelize_rate(c: dict) -> tuple[str, float, float] | None:
    """(step, ms, G atomics/s) of a PSM configuration whose splats were counted; atomics are the
    accumulator's adds and the occupancy ORs."""
    splats = c.get("splats") or {}
    step = VOXELIZE_STEPS.get(c["settings"].get("psm.voxelize"))
    ms = scope_ms(c, step) if step else None
    if not splats or not ms:
        return None
    atomics = splats["accumulator_adds"] + splats["occupancy_ors"]
    return step, ms, atomics / (ms * 1e-3) / 1e9


def atomic_rate_tables(doc: dict) -> list[str]:
    probes = doc.get("atomic_rate") or []
    if not probes:
        return []
    out = section("Atomics probe (shaders/bench/atomics.comp: imageAtomicAdd of 1 into r32ui, result unread)", "size",
                  "pattern", "M adds>", "median ms [p10–p90]>", "G atomics/s>")
    out += [row("x".join(str(v) for v in r["size"]), r["pattern"], f"{r['adds'] / 1e6:.4g}",
                spread(r), fmt(r["g_atomics_per_s"], ".4g"))
            for r in probes]
    boxes, scattered = probe_rate(doc, "boxes"), probe_rate(doc, "scattered")
    rows = [(c, voxelize_rate(c)) for c in doc["configs"] if c["suite"] == "psm"]
    rows = [(c, r) for c, r in rows if r]
    if not rows:
        return out
    out += ["", "PSM voxelization by its splats (counted after the timed frames; compute: one global atomic add per "
                "splatted texel, plus an atomic OR per occupancy tile with psm.coverage, set beside the probe's "
                "patterns; raster blends and binned sums the same texels: their splats and step times, no rate):", "",
            *table_head("configuration", "step", "M splats>", "M atomics>", "step ms>", "G atomics/s>",
                        "% of boxes probe>", "% of scattered probe>")]
    for c, (step, ms, rate) in rows:
        s = c["splats"]
        atomic = c["settings"].get("psm.voxelize") == "compute"
        pct = [f"{100 * rate / p:.0f}%" if atomic and p else "—" for p in (boxes, scattered)]
        out.append(row(c["label"], step, f"{s['accumulator_adds'] / 1e6:.4g}",
                       f"{(s['accumulator_adds'] + s['occupancy_ors']) / 1e6:.4g}" if atomic else "—",
                       fmt(ms), f"{rate:.4g}" if atomic else "—", *pct))
    return out
