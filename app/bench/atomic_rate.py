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


def voxelize_step(c: dict) -> tuple[str, float, int] | None:
    """(step, its median ms, atomics) of a PSM configuration whose splats were counted; its
    atomics are the accumulator's adds and the occupancy ORs (issued as global atomics only by
    psm.voxelize=compute)."""
    splats = c.get("splats") or {}
    step = VOXELIZE_STEPS.get(c["settings"].get("psm.voxelize"))
    ms = scope_ms(c, step) if step else None
    if not splats or not ms:
        return None
    return step, ms, splats["accumulator_adds"] + splats["occupancy_ors"]


def atomic_rate_tables(doc: dict) -> list[str]:
    probes = doc.get("atomic_rate") or []
    if not probes:
        return []
    out = section("Atomics probe (shaders/bench/atomics.comp: imageAtomicAdd of 1 into r32ui, result unread)", "size",
                  "pattern", "M adds>", "median ms [p10–p90]>", "G atomics/s>")
    out += [row("x".join(str(v) for v in r["size"]), r["pattern"], f"{r['adds'] / 1e6:.4g}",
                spread(r), fmt(r["g_atomics_per_s"], ".4g"))
            for r in probes]
    probe_rates = [probe_rate(doc, p) for p in ("boxes", "scattered")]
    rows = [(c, v) for c in doc["configs"] if c["suite"] == "psm" and (v := voxelize_step(c))]
    if not rows:
        return out
    out += ["", "PSM voxelization by its splats (counted after the timed frames; compute: one global atomic add per "
                "splatted texel, plus an atomic OR per occupancy tile with psm.coverage, set beside the probe's "
                "patterns; raster blends and binned sums the same texels: their splats and step times, no rate):", "",
            *table_head("configuration", "step", "M splats>", "M atomics>", "step ms>", "G atomics/s>",
                        "% of boxes probe>", "% of scattered probe>")]
    for c, (step, ms, atomics) in rows:
        splatted = f"{c['splats']['accumulator_adds'] / 1e6:.4g}"
        if c["settings"].get("psm.voxelize") != "compute":
            out.append(row(c["label"], step, splatted, "—", fmt(ms), "—", "—", "—"))
            continue
        rate = atomics / (ms * 1e-3) / 1e9
        out.append(row(c["label"], step, splatted, f"{atomics / 1e6:.4g}", fmt(ms), f"{rate:.4g}",
                       *(f"{100 * rate / p:.0f}%" if p else "—" for p in probe_rates)))
    return out
