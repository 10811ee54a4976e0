"""The issue's performance targets (issue 6), each judged on figures of one run (medians), with
the talk's figure beside it for comparison (app/bench/talk_figures.toml)."""
from __future__ import annotations

from app.bench.configs import TALK
from app.bench.frame_suite import frame_targets
from app.bench.lookup import (TALK_PARTICLES, TALK_PSM_SIZE, count_text, fmt, fmt_ms, limit_row, psm_size_text, ratio, scope_ms,
                              talk_psm, talk_ssao)
from app.profile import AUTO, PATH_KEY_BY_NAME, find_profile, resolve_value
from app.settings import SCHEMA_BY_KEY, Settings

PSM_LIMIT_MS = 0.15  # clear + voxelize + propagate at the talk's configuration
PSM_EXTREME_LIMIT_MS = 0.5
# issue 13: psm.voxelize=binned on the H100, 8K large particles, dense, totals
BINNED_LIMIT_MS = {(256, 256): 0.06, (512, 256): 0.2}
COVERAGE_SPEEDUP = 1.4  # propagation on the sparse scene
BANDWIDTH_FRACTION = 0.5  # of a plain copy's
SSAO_RASTER_SPEEDUP = {(1920, 1200): 2.0, (2560, 1600): 3.0}  # 4x4 vs full-res, per size
SSAO_COMPUTE_SIZE = (2560, 1600)
SSAO_COMPUTE_LIMIT_MS = 0.15
SSAO_COMPUTE_SPEEDUP = 3.0
# issue 12: CPU per frame, flat in the particle count (particles -> ms)
CPU_LIMITS_MS = {8192: 0.8, 1_000_000: 1.0}
PARTICLE_STEPS_COUNT = 1_000_000  # issue 12: update + bounds + fit + sort <= 0.3 ms at 1M particles
PARTICLE_STEPS_LIMIT_MS = 0.3


def schema_default(key: str, doc: dict | None = None):
    """A setting's default: the targets are judged on what a user gets without --set; for a path
    key (default auto), what auto takes on the run's GPU (its profile, or the built-in rule)."""
    value = SCHEMA_BY_KEY[key].default
    if value == AUTO:
        res = find_profile(str((doc or {}).get("device", {}).get("renderer", "")))
        value = resolve_value(PATH_KEY_BY_NAME[key], Settings(), res)[0]
    return value


def speedup_row(name, slow_cfg, fast_cfg, scope, least, baseline_text) -> dict:
    """A target "``scope`` of ``fast_cfg`` is at least ``least`` times faster than of ``slow_cfg``"."""
    slow, fast = scope_ms(slow_cfg, scope), scope_ms(fast_cfg, scope)
    r = ratio(slow, fast)
    return {"target": name, "goal": f">= {least:g}x", "measured": r, "unit": "x",
            "baseline": f"{baseline_text}; here {fmt_ms(slow)} -> {fmt_ms(fast)} ms",
            "ratio": None if r is None else r / least, "met": None if r is None else r >= least,
            "config": fast_cfg["label"] if fast_cfg else None}


def psm_targets(doc: dict) -> list[dict]:
    rows = []
    for coverage in (False, True):
        raster = talk_psm(doc, "dense", coverage, "raster")
        rows.append(limit_row(
            f"PSM {TALK_PSM_SIZE} {TALK_PARTICLES}, coverage {'on' if coverage else 'off'}: clear + voxelize + propagate",
            talk_psm(doc, "dense", coverage), "psm.total", PSM_LIMIT_MS,
            f"talk {TALK.gpu}: {TALK.psm[coverage].total_ms:.2f} ms; "
            f"the talk's raster voxelization here: {fmt_ms(scope_ms(raster, 'psm.total'))} ms"))
    extreme = {"psm__resolution": TALK.extreme_resolution, "psm__depth": TALK.extreme_depth}
    extreme_text = psm_size_text(TALK.extreme_resolution, TALK.extreme_depth)
    raster = talk_psm(doc, "dense", True, "raster", **extreme)
    rows.append(limit_row(
        f"PSM {extreme_text} {TALK_PARTICLES} (coverage on): total",
        talk_psm(doc, "dense", True, **extreme), "psm.total", PSM_EXTREME_LIMIT_MS,
        f"talk: {extreme_text} as the 'extreme' setting; raster voxelization here: "
        f"{fmt_ms(scope_ms(raster, 'psm.total'))} ms"))
    for (res, depth), most_ms in BINNED_LIMIT_MS.items():
        size = {"psm__resolution": res, "psm__depth": depth}
        compute = talk_psm(doc, "dense", True, **size)
        rows.append(limit_row(
            f"PSM {psm_size_text(res, depth)} {TALK_PARTICLES}, binned voxelization (coverage on): total",
            talk_psm(doc, "dense", True, "binned", **size), "psm.total", most_ms,
            f"issue 13; compute voxelization here: {fmt_ms(scope_ms(compute, 'psm.total'))} ms"))
    return rows + coverage_targets(doc)


def coverage_targets(doc: dict) -> list[dict]:
    tiles = schema_default("psm.coverage_tiles")
    off, on = TALK.psm[False], TALK.psm[True]
    talk_size = f"{TALK_PSM_SIZE} rgba8"
    rows = []
    for voxelize in ("compute", "raster"):
        rows.append(speedup_row(
            f"coverage: propagation speed-up on the sparse scene ({talk_size}, {voxelize} voxelization, "
            f"{tiles}x{tiles} mask)", talk_psm(doc, "sparse", False, voxelize),
            talk_psm(doc, "sparse", True, voxelize, psm__coverage_tiles=tiles), "psm.propagate", COVERAGE_SPEEDUP,
            f"talk: {off.propagate_ms / on.propagate_ms:.2f}x"))
        rows.append(speedup_row(
            f"coverage: never slower on the dense scene ({talk_size}, {voxelize} voxelization, {tiles}x{tiles} "
            "mask, total)", talk_psm(doc, "dense", False, voxelize),
            talk_psm(doc, "dense", True, voxelize, psm__coverage_tiles=tiles), "psm.total", 1.0,
            f"talk: total {off.total_ms:.2f} -> {on.total_ms:.2f} ms"))
    return rows


def bandwidth_targets(doc: dict) -> list[dict]:
    """Propagation's achieved bandwidth against the DRAM-sized copy of the same run."""
    dram = max(doc["bandwidth"], key=lambda b: b["bytes_copied"]) if doc["bandwidth"] else None
    copy_gbs = dram["gb_per_s"] if dram else None
    talk_size = f"{TALK_PSM_SIZE} rgba8"
    rows = []
    for voxelize in ("compute", "raster"):
        prop = talk_psm(doc, "dense", False, voxelize)
        achieved = prop.get("propagate_gb_per_s") if prop else None
        frac = ratio(achieved, copy_gbs)
        rows.append({"target": f"PSM propagation bandwidth >= {BANDWIDTH_FRACTION:.0%} of a plain copy's "
                               f"({talk_size}, coverage off, {voxelize} voxelization)",
                     "goal": f">= {BANDWIDTH_FRACTION:g}", "measured": frac, "unit": "fraction",
                     "baseline": f"propagation {fmt(achieved, '.4g')} GB/s vs copy of "
                                 f"{dram['bytes_copied'] >> 20 if dram else '?'} MiB {fmt(copy_gbs, '.4g')} GB/s",
                     "ratio": None if frac is None else frac / BANDWIDTH_FRACTION,
                     "met": None if frac is None else frac >= BANDWIDTH_FRACTION,
                     "config": prop["label"] if prop else None})
    return rows


def ssao_targets(doc: dict) -> list[dict]:
    rows = []
    for size, least in SSAO_RASTER_SPEEDUP.items():
        talk = TALK.ssao[size]
        rows.append(speedup_row(
            f"SSAO raster {size[0]}x{size[1]}: 4x4 vs full-res jittered (total)", talk_ssao(doc, size, 1, "raster"),
            talk_ssao(doc, size, 4, "raster"), "ssao.total", least,
            f"talk: {talk.full_res_ms / talk.interleaved_ms:.1f}x"))
    fetch, fused = schema_default("ssao.layer_fetch", doc), schema_default("ssao.fused_interleave", doc)
    variant = f"{fetch} loads" + (", fused interleave" if fused else "")
    size, talk = SSAO_COMPUTE_SIZE, TALK.ssao[SSAO_COMPUTE_SIZE]
    fast = talk_ssao(doc, size, 4, "compute", fetch, fused)
    rows.append(limit_row(f"SSAO compute {size[0]}x{size[1]} 4x4 ({variant}): deinterleave + AO + interleave",
                          fast, "ssao.total", SSAO_COMPUTE_LIMIT_MS, f"talk {TALK.gpu}: {talk.interleaved_ms} ms"))
    rows.append(speedup_row(f"SSAO compute {size[0]}x{size[1]}: 4x4 ({variant}) vs full-res jittered (total)",
                            talk_ssao(doc, size, 1, "compute"), fast, "ssao.total", SSAO_COMPUTE_SPEEDUP,
                            f"talk: {talk.full_res_ms / talk.interleaved_ms:.1f}x"))
    return rows


def cpu_targets(doc: dict) -> list[dict]:
    rows = []
    for particles, limit in CPU_LIMITS_MS.items():
        cpu = next((c for c in doc.get("cpu", []) if c["particles"] == particles), None)
        frame_ms = cpu["frame"].get("median_ms") if cpu else None  # a merged row may hold an empty frame
        size = cpu["settings"].get("render.size") if cpu else None
        count = count_text(particles)
        rows.append({"target": f"CPU time per frame at {count} particles (Python + driver)",
                     "goal": f"<= {limit:g} ms", "measured": frame_ms,
                     "unit": "ms", "baseline": "the GPU, not Python, should bound the frame",
                     "ratio": ratio(limit, frame_ms), "met": None if frame_ms is None else frame_ms <= limit,
                     "config": f"default scene, {size[0]}x{size[1]}" if cpu else None})
    return rows


def particle_target(doc: dict) -> dict:
    cfg = next((c for c in doc["configs"] if c["suite"] == "particles"
                and c["settings"]["particles.count"] == PARTICLE_STEPS_COUNT), None)
    return limit_row(f"GPU particle bounds + volume fit + sort at {count_text(PARTICLE_STEPS_COUNT)} particles",
                     cfg, "particles.steps", PARTICLE_STEPS_LIMIT_MS,
                     "numpy on the CPU before issue 12: sort 28 ms + volume fit 6 ms at 1M (docs/benchmarks.md)")


def check_targets(doc: dict) -> list[dict]:
    """The issue's performance targets, each from figures of this run (medians), in order."""
    return (psm_targets(doc) + bandwidth_targets(doc) + ssao_targets(doc) + [particle_target(doc), *cpu_targets(doc)]
            + frame_targets(doc))
