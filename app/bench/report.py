"""The files of a bench run, written from its results document: results.json, results.csv (one
row per configuration and scope), tables.md (the talk's tables side by side with this run's
medians, the targets, bandwidth and CPU) and, with matplotlib, the plots (app/bench/plots.py)."""
from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

from app import DEFAULT_SCENE
from app.bench.configs import (BEYOND_L2_SIZE, DENSE_PARTICLES, FINER_TILES, GROUP_SHAPES, PARTICLE_STEPS, PARTICLES_FIXED,
                               PSM_FIXED, SAMPLE_ORDERS, SSAO_COMPARED, SWEPT_KEYS, TALK, TALK_SIZES, TUNING_SIZES)
from app.bench.lookup import (PSM_STEPS, SSAO_STEPS, TALK_PARTICLES, TALK_PSM_SIZE, fmt, fmt_ms, pct, ratio, scope_ms,
                              talk_psm, talk_ssao)
from app.bench.lookup import cell as _cell, row as _row, section as _section, spread as _spread, table_head as _table_head
from app.bench.defaults import defaults_table
from app.bench.atomic_rate import atomic_rate_tables
from app.bench.fill_rate import fill_rate_tables
from app.bench.frame_suite import frame_table
from app.bench.particle_paths import particle_paths_table
from app.bench.plots import write_plots
from app.bench.screen import EQUAL_COLOR_255, EQUAL_HDR_ULP, equal_output, fastest_lines, hdr_ulp, path_label
from app.fileio import atomic_write_text
from app.particles.sort import SORT_TRAFFIC_PER_PARTICLE, sort_traffic_bytes
from app.ssao.cache_fit import CacheFit

# Columns of results.csv (one row per configuration and scope), in order.
CSV_COLUMNS = ("config", "suite", "scene", "label", *SWEPT_KEYS, "scope", "median_ms", "p10_ms", "p90_ms", "n",
               "gb_per_s", "error_metric", "error", "note")
TALK_GPU = f"talk {TALK.gpu}"


def _status(met) -> str:
    return "not measured" if met is None else ("met" if met else "**missed**")


def _scene_file(doc, scene) -> str:
    for c in doc["configs"]:
        if c["scene"] == scene:
            try:
                return str(Path(c["scene_file"]).resolve().relative_to(Path(DEFAULT_SCENE).resolve().parents[2]))
            except ValueError:
                return c["scene_file"]
    return "?"


def _header(doc: dict) -> list[str]:
    dev = doc["device"]
    return ["# psmlab bench: the talk's tables, measured", "",
            f"- device: {dev.get('renderer')} ({dev.get('vendor')}, {dev.get('version')})",
            f"- date: {doc['date']}", f"- command: `{doc['command']}`",
            f"- GPU times: median of {doc['frames']} frames after {doc['warmup']} warm-up frames, GL timer queries "
            f"(non-blocking ring), [p10–p90] in brackets" + (" — **quick sweep: not representative**" if doc["quick"] else ""),
            *(f"- merged: {m['file']} ({', '.join(m['suites'])}; {m['date']})" for m in doc.get("merged_from", ())),
            ""]


def _psm_table(doc: dict) -> list[str]:
    """The talk's PSM generation table (no opt / coverage opt) beside both voxelizations."""
    out = [f"## PSM {TALK_PSM_SIZE}, {TALK_PARTICLES}", "",
           f"Dense scene: `{_scene_file(doc, 'dense')}` with " + ", ".join(f"{k}={v}" for k, v in DENSE_PARTICLES.items())
           + ", psm.format=rgba8, " + ", ".join(f"{k}={_csv_value(v)}" for k, v in PSM_FIXED.items()) + ".", ""]
    out += [f"Columns: the talk's {TALK.gpu} figures; here with the talk's voxelization (geometry shader + "
            "multiplicative blending, psm.voxelize=raster, compute clear) and with psm.voxelize=compute (integer "
            "atomics into an accumulator; no psm.clear step: propagation zeroes the accumulator it reads and the next "
            "frame's coverage mask and occupancy bits).", "",
            *_table_head("step", f"{TALK_GPU}, no opt>", "raster, coverage off>", "compute, coverage off>",
                         f"{TALK_GPU}, coverage opt>", "raster, coverage on>", "compute, coverage on>")]
    cols = {(cov, vox): talk_psm(doc, "dense", cov, vox) for cov in (False, True) for vox in ("raster", "compute")}
    for scope, step, figure in PSM_STEPS + (("psm.total", "total", "total_ms"),):
        t_off, t_on = getattr(TALK.psm[False], figure), getattr(TALK.psm[True], figure)
        out.append(f"| {step} | {t_off:.2f} | {_cell(cols[False, 'raster'], scope)} | {_cell(cols[False, 'compute'], scope)} "
                   f"| {t_on:.2f} | {_cell(cols[True, 'raster'], scope)} | {_cell(cols[True, 'compute'], scope)} |")
    binned = {cov: talk_psm(doc, "dense", cov, "binned") for cov in (False, True)}
    if any(binned.values()):
        out += ["", "psm.voxelize=binned (no clear; psm.bin: count, prefix sum, scatter; psm.voxelize_propagate: one "
                    "work group per tile, STEPS 2-3 fused), coverage off / on: "
                + "; ".join(f"bin {_cell(c, 'psm.bin')} + voxelize/propagate {_cell(c, 'psm.voxelize_propagate')} = "
                            f"{_cell(c, 'psm.total')} ms" for c in binned.values()) + "."]
    return out


def _psm_variants(doc: dict) -> list[str]:
    """The sparse scene's coverage speed-up, finer coverage masks, and the raster clear."""
    out = []
    talk_speedup = TALK.psm[False].propagate_ms / TALK.psm[True].propagate_ms
    for vox in ("raster", "compute", "binned"):
        # binned skips empty tiles whatever psm.coverage says: its fused step is the propagation here
        scope, step = ("psm.voxelize_propagate", "fused voxelize/propagate") if vox == "binned" else ("psm.propagate", "propagation")
        s_off, s_on = talk_psm(doc, "sparse", False, vox), talk_psm(doc, "sparse", True, vox)
        if s_off or s_on:
            out += ["", f"Sparse scene (`{_scene_file(doc, 'sparse')}`), same settings, psm.voxelize={vox}: {step} "
                        f"{_cell(s_off, scope)} ms without coverage, {_cell(s_on, scope)} ms with "
                        f"({fmt(ratio(scope_ms(s_off, scope), scope_ms(s_on, scope)), '.2f')}x; "
                        f"talk: {talk_speedup:.2f}x)."]
    finer = [talk_psm(doc, scene, True, vox, psm__coverage_tiles=tiles)
             for tiles in FINER_TILES for vox in ("raster", "compute") for scene in ("dense", "sparse")]
    if any(finer):
        t = TALK.coverage_tiles
        out += ["", f"Coverage mask size (psm.coverage_tiles; the talk's is {t}), same settings, coverage on: "
                    "propagation / total ms, against coverage off.", "",
                *_table_head("voxelize", "scene", "coverage off>", f"{t}x{t} (talk)>", *(f"{n}x{n}>" for n in FINER_TILES))]
        for vox in ("raster", "compute"):
            for scene in ("dense", "sparse"):
                cells = [talk_psm(doc, scene, False, vox), talk_psm(doc, scene, True, vox)]
                cells += [talk_psm(doc, scene, True, vox, psm__coverage_tiles=n) for n in FINER_TILES]
                out.append(f"| {vox} | {scene} | " + " | ".join(
                    f"{fmt_ms(scope_ms(c, 'psm.propagate'))} / {fmt_ms(scope_ms(c, 'psm.total'))}" for c in cells) + " |")
    r_off = talk_psm(doc, "dense", False, "raster", psm__clear="raster")
    r_on = talk_psm(doc, "dense", True, "raster", psm__clear="raster")
    if r_off or r_on:
        out += ["", f"Raster voxelization with psm.clear=raster (the naive prototype's): clear {_cell(r_off, 'psm.clear')} / "
                    f"{_cell(r_on, 'psm.clear')} ms, total {_cell(r_off, 'psm.total')} / {_cell(r_on, 'psm.total')} ms "
                    f"(coverage off / on)."]
    return out


def _ssao_tables(doc: dict) -> list[str]:
    """Per talk size: the talk's 4x4 steps and full-res time beside the raster and compute paths."""
    out = ["", "## SSAO: 4x4 interleaved vs full-res jittered", "",
           f"Default scene, {SSAO_COMPARED['ssao.radius_px']:g} px radius, {SSAO_COMPARED['ssao.samples']} samples, blur off, "
           "psm.mode=off, no particles. Full-res has a single AO step.", ""]
    for size in TALK_SIZES:
        w, h = size
        talk = TALK.ssao[size]
        fours = (talk_ssao(doc, size, 4, "raster"), talk_ssao(doc, size, 4, "compute"),
                 talk_ssao(doc, size, 4, "compute", "buffer"), talk_ssao(doc, size, 4, "compute", fused=True))
        r1, c1 = talk_ssao(doc, size, 1, "raster"), talk_ssao(doc, size, 1, "compute")
        out += [f"### {w}x{h}", "", *_table_head("step", f"{TALK_GPU}>", "here, raster>", "here, compute>",
                                                 "here, compute, buffer loads>", "here, compute, fused interleave>")]
        steps = [(f"STEP {i}: {label}", scope, getattr(talk, figure))
                 for i, (scope, label, figure) in enumerate(SSAO_STEPS, 1)]
        for step, scope, tv in steps + [("4x4 total", "ssao.total", talk.interleaved_ms)]:
            out.append(f"| {step} | {tv:.2f} | " + " | ".join(_cell(c, scope) for c in fours) + " |")
        out.append(f"| full-res jittered | {talk.full_res_ms:.2f} | {_cell(r1, 'ssao.total')} | {_cell(c1, 'ssao.total')} "
                   f"| {_cell(c1, 'ssao.total')} | {_cell(c1, 'ssao.total')} |")
        sp = [ratio(scope_ms(full, "ssao.total"), scope_ms(four, "ssao.total")) for full, four in zip((r1, c1, c1, c1), fours)]
        out += [f"| speed-up | {talk.full_res_ms / talk.interleaved_ms:.1f}x | "
                + " | ".join(f"{fmt(x, '.2f')}x" for x in sp) + " |", ""]
    return out


def _beyond_l2_table(doc: dict) -> list[str]:
    """7680x4320, compute: the steps of full-res, 2x2 and 4x4 (separate, fused), and the ratios
    issue 14 item 3 asks for (4x4 faster than 2x2, and at least 3x full-res)."""
    size = BEYOND_L2_SIZE
    c = {(n, fused): talk_ssao(doc, size, n, "compute", fused=fused) for n in (1, 2, 4) for fused in (False, True)}
    if not any(c.values()):
        return []
    out = _section(f"SSAO beyond the L2: {size[0]}x{size[1]}, compute", "variant", "deinterleave>", "AO>", "interleave>",
                   "total>")
    for (n, fused), cfg in c.items():
        if n > 1 or not fused:
            out.append(_row(("full-res" if n == 1 else f"{n}x{n}") + (" fused" if fused else ""),
                            *(_cell(cfg, s) for s in ("ssao.deinterleave", "ssao.ao", "ssao.interleave", "ssao.total"))))
    t = {k: scope_ms(v, "ssao.total") for k, v in c.items()}
    full = t[1, False]
    out += ["", *_table_head("ratio of totals", "separate>", "fused>", "goal")]
    out.append(_row("2x2 / 4x4", fmt(ratio(t[2, False], t[4, False]), ".2f"), fmt(ratio(t[2, True], t[4, True]), ".2f"),
                    "> 1: 4x4 faster than 2x2"))
    out.append(_row("full-res / 4x4", fmt(ratio(full, t[4, False]), ".2f"), fmt(ratio(full, t[4, True]), ".2f"), ">= 3"))
    out.append(_row("full-res / 2x2", fmt(ratio(full, t[2, False]), ".2f"), fmt(ratio(full, t[2, True]), ".2f"), "—"))
    return out


def _normals_table(doc: dict) -> list[str]:
    """The interleaved compute path with each layer's own normals (RGBA16F, or octahedral in
    32 bits) against the full-res normal fetch of before (issue 14 item 2): the AO step loses its
    stride-N normal fetch, the deinterleave gains a read of the normals (8 bytes a pixel) and a
    write of them (8 or 4 bytes); the totals say which wins."""
    variants = ("layers", "layers_oct", "full")
    rows = [(size, n, [talk_ssao(doc, size, n, "compute", normal_fetch=v) for v in variants])
            for size in (*TALK_SIZES, BEYOND_L2_SIZE) for n in (2, 4)]
    if not any(cfgs[2] for *_, cfgs in rows):
        return []
    out = _section("SSAO normals per layer (ssao.normal_fetch), compute: layers / layers_oct / full", "size", "mode",
                   "deinterleave ms>", "AO step ms>", "total ms>", "full / layers>", "full / layers_oct>")
    for (w, h), n, cfgs in rows:
        cells = [" / ".join(fmt_ms(scope_ms(c, s)) for c in cfgs) for s in ("ssao.deinterleave", "ssao.ao", "ssao.total")]
        totals = [scope_ms(c, "ssao.total") for c in cfgs]
        out.append(_row(f"{w}x{h}", f"{n}x{n}", *cells, fmt(ratio(totals[2], totals[0]), ".2f") + "x",
                        fmt(ratio(totals[2], totals[1]), ".2f") + "x"))
    return out


def _tuning_line(doc, size, n, name, values, key) -> str:
    """One row of the tuning table: the AO step per value of ``key``, the fastest in bold."""
    cells = {v: scope_ms(talk_ssao(doc, size, n, "compute", **{key: v}), "ssao.ao") for v in values}
    best = min((ms, v) for v, ms in cells.items() if ms is not None)[1] if any(cells.values()) else None
    return _row(f"{size[0]}x{size[1]}", "full-res" if n == 1 else f"{n}x{n}", name,
                ", ".join(f"{v} **{fmt_ms(ms)}**" if v == best else f"{v} {fmt_ms(ms)}" for v, ms in cells.items()))


def _tuning_tables(doc: dict) -> list[str]:
    """AO step ms by work-group shape (tuned order) and by sample order (tuned shape), per
    interleave factor: what app/ssao/params.py TUNED_GROUP_SHAPE / TUNED_SAMPLE_ORDER pick from."""
    if not any(talk_ssao(doc, size, 1, "compute", group_shape=GROUP_SHAPES[0]) for size in TUNING_SIZES):
        return []
    out = _section("SSAO AO step by work-group shape and sample order (compute; fastest in bold)", "size", "mode",
                   "swept", "AO step ms")
    for size in TUNING_SIZES:
        for n in (1, 2, 4):
            out.append(_tuning_line(doc, size, n, "ssao.group_shape", GROUP_SHAPES, "group_shape"))
            out.append(_tuning_line(doc, size, n, "ssao.sample_order", SAMPLE_ORDERS, "sample_order"))
    return out


def _cache_table(doc: dict) -> list[str]:
    """The cache model's fit to this run's AO-step times, and its hit rates beside the talk's
    measured ones only where the fit predicts."""
    fit = doc.get("cache_fit") or {}
    if not fit:
        return []
    out = ["", "## Texture-cache model (app/ssao/cache_model.py) fitted to this run (app/bench/calibration.py)", ""]
    if "note" in fit:
        return out + [fit["note"] + "."]
    out.append(f"Fit over {fit['observations']} compute AO-step times (size x radius x samples x interleave): "
               f"{fit['label']}; AO ms = {fit['ms_fixed']:.4f} + {fit['ns_per_fetch']:.4g} ns x depth fetches + "
               f"{fit['ns_per_miss']:.4g} ns x modeled misses; without the miss term R² "
               f"{fit['r2_without_cache']:.3f}.")
    if not fit["predicts"]:
        return out + ["", "**The model does not predict this GPU's AO-step times**: no modeled hit rates are shown, "
                          "and none beside the talk's measured rates."]
    cache_rows = [c for c in doc.get("cache_model", []) if "hit_rates" in c]
    if cache_rows:
        out += ["", f"### Texture-cache hit rates: modeled with the cache fitted on {fit['gpu']}, beside the talk's "
                    "measured ones", "",
                *_table_head("size", "talk non-interleaved>", "model full-res>", "model 2x2>", "talk 4x4>", "model 4x4>")]
        for c in cache_rows:
            hits = {h["interleave"]: h["hit_rate"] for h in c["hit_rates"]}
            talk = TALK.ssao.get(tuple(c["size"]))
            t1, t4 = (f"{talk.hit_rate_full_res:.0%}", f"{talk.hit_rate_4x4:.0%}") if talk else ("—", "—")
            out.append(f"| {c['size'][0]}x{c['size'][1]} | {t1} | {pct(hits.get(1))} | {pct(hits.get(2))} | {t4} | "
                       f"{pct(hits.get(4))} |")
        out.append("")
    return out + [c["note"] for c in doc.get("cache_model", []) if "note" in c]


def _targets_table(doc: dict) -> list[str]:
    out = ["## Performance targets (issue 6), from this run", "",
           *_table_head("target", "goal", "measured>", "status", "baseline, for comparison", "configuration")]
    for t in doc["targets"]:
        unit = {"ms": " ms", "x": "x", "fraction": ""}[t["unit"]]
        out.append(f"| {t['target']} | {t['goal']} | {fmt(t['measured'], '.3f')}{unit if t['measured'] is not None else ''} | "
                   f"{_status(t['met'])} | {t['baseline']} | {t['config'] or '—'} |")
    return out


def _bandwidth_tables(doc: dict) -> list[str]:
    if not doc["bandwidth"]:
        return []
    out = _section("Memory bandwidth probe (shaders/bench/copy.comp)", "copy", "median ms [p10–p90]>",
                   "GB/s (read + write)>")
    out += [_row(f"{b['bytes_copied'] / (1 << 20):g} MiB", _spread(b), fmt(b["gb_per_s"], ".4g")) for b in doc["bandwidth"]]
    props = [c for c in doc["configs"] if c.get("propagate_gb_per_s")]
    if props:
        out += ["", "PSM propagation, coverage off (every ray; bytes: raster voxelization = array read once + written once; compute = accumulator read once + array written once):", "",
                *_table_head("configuration", "MiB moved>", "propagate ms>", "GB/s>")]
        out += [_row(c["label"], f"{c['propagate_bytes'] / (1 << 20):g}", _cell(c, "psm.propagate"),
                     f"{c['propagate_gb_per_s']:.4g}") for c in props]
    return out + _write_once_floor_table(doc)


def _write_once_floor_table(doc: dict) -> list[str]:
    """Each PSM configuration's total against the physical floor: its PSM array written once at
    the fastest copy probe's rate (issue 13: 16 MiB at 256³ rgba8)."""
    copy_gbs = _copy_gbs(doc)
    rows = [c for c in doc["configs"] if c.get("psm_bytes") and scope_ms(c, "psm.total")]
    if not copy_gbs or not rows:
        return []
    out = ["", f"PSM total against the write-once floor (the PSM array written once at the copy probe's "
               f"{copy_gbs:.4g} GB/s):", "",
           *_table_head("configuration", "PSM MiB>", "floor ms>", "total ms>", "% of floor>")]
    for c in rows:
        floor_ms = c["psm_bytes"] / (copy_gbs * 1e9) * 1e3
        out.append(_row(c["label"], f"{c['psm_bytes'] / (1 << 20):g}", f"{floor_ms:.4f}", _cell(c, "psm.total"),
                        f"{100 * floor_ms / scope_ms(c, 'psm.total'):.1f}%"))
    return out


def _texture_rate_tables(doc: dict) -> list[str]:
    """The texture-rate probe, and each compute AO step's fetch rate as a share of the
    scattered probe of the same run (the AO step's depth fetches: pixels x samples)."""
    probes = doc.get("texture_rate") or []
    if not probes:
        return []
    out = _section("Texture-rate probe (shaders/bench/fetch.comp, R32F texelFetch)", "size", "pattern",
                   "median ms [p10–p90]>", "G fetches/s>")
    out += [_row(f"{r['size'][0]}x{r['size'][1]}", r["pattern"], _spread(r), fmt(r["g_fetches_per_s"], ".4g")) for r in probes]
    scattered = max((r["g_fetches_per_s"] or 0.0 for r in probes if r["pattern"] == "scattered"), default=0.0)
    rows = [c for c in doc["configs"] if c["suite"] == "ssao" and c["settings"].get("ssao.path") == "compute"
            and scope_ms(c, "ssao.ao")]
    if scattered and rows:
        out += ["", "Compute AO step against the fastest scattered probe above (depth fetches = pixels x samples):", "",
                *_table_head("configuration", "AO step ms>", "G fetches/s>", "% of probe>")]
        for c in rows:
            w, h = c["settings"]["render.size"]
            rate = w * h * c["settings"]["ssao.samples"] / (scope_ms(c, "ssao.ao") * 1e-3) / 1e9
            out.append(_row(c["label"], _cell(c, "ssao.ao"), f"{rate:.4g}", f"{100 * rate / scattered:.0f}%"))
    return out


def _copy_gbs(doc: dict) -> float:
    """The fastest copy probe of the document (GB/s, read + write), 0 without one."""
    return max((b["gb_per_s"] or 0.0 for b in doc.get("bandwidth") or []), default=0.0)


def _particles_table(doc: dict) -> list[str]:
    """The particles suite: the GPU steps that replaced the CPU's per-particle work (issue 12),
    and the sort against its bandwidth floor (its least traffic at the copy probe's rate)."""
    rows = [c for c in doc["configs"] if c["suite"] == "particles"]
    if not rows:
        return []
    copy_gbs = _copy_gbs(doc)
    out = _section("Particles on the GPU: bounds, volume fit, back-to-front sort", "particles>", "bounds ms>",
                   "fit ms>", "sort ms>", "bounds + fit + sort ms>", "draw ms>", "fit excess (texels)>",
                   "order = numpy's>", "sort floor ms>", "sort % of floor>")
    for c in rows:
        acc = c.get("accuracy") or {}
        excess, same = acc.get("value"), acc.get("order_match")
        n, sort_ms = c["settings"]["particles.count"], scope_ms(c, "particles.sort")
        floor = sort_traffic_bytes(n) / (copy_gbs * 1e9) * 1e3 if copy_gbs else None
        out.append(_row(n, *(_cell(c, s) for s in PARTICLE_STEPS),
                        _cell(c, "particles.steps"), _cell(c, "particles.draw"),
                        fmt(excess, ".3f"), "—" if same is None else f"{100 * same:.2f}%", fmt(floor, ".4f"),
                        f"{100 * floor / sort_ms:.1f}%" if floor and sort_ms else "—"))
    out += ["", "Settings: " + ", ".join(f"{k}={_csv_value(rows[0]['settings'][k])}" for k in PARTICLES_FIXED)
            + ". Fit excess: how far the GPU box lies outside the CPU float64 fit's on its worst face "
              "(the tests hold it under one texel); order: the share of draw indices equal to the numpy sort's. "
              f"Sort floor: {SORT_TRAFFIC_PER_PARTICLE} bytes a particle (app/particles/sort.py) at the copy probe's "
              + (f"{copy_gbs:.4g} GB/s" if copy_gbs else "rate (none measured in this document: run the psm suite too, or merge)")
              + "; a sort far below it is bound by its dispatches and barriers, not by memory."]
    return out


def _screen_table(doc: dict) -> list[str]:
    """The screen suite (issue 16 item 4): composite and output by path, and each one's fastest
    path at equal output (what their settings' defaults become)."""
    rows = [c for c in doc["configs"] if c["suite"] == "screen"]
    if not rows:
        return []
    out = _section("Full-screen passes by path: fragment vs compute (screen suite)", "size", "path", "geometry ms>",
                   "composite ms>", "output ms>", "max colour Δ vs fragment (1/255)>", "max HDR Δ (float16 steps)>",
                   "equal output")
    for c in rows:
        acc = c.get("accuracy") or {}
        ulp = hdr_ulp(acc)
        same = "—" if acc.get("value") is None else ("yes" if equal_output(c) else "**no**")
        w, h = c["settings"]["render.size"]
        out.append(_row(f"{w}x{h}", path_label(c), _cell(c, "geometry"), _cell(c, "composite"), _cell(c, "output"),
                        fmt(acc.get("value"), "g"), fmt(ulp, "g"), same))
    return out + ["", f"Equal output: within {EQUAL_COLOR_255} step of the fragment path's 8-bit image and "
                      f"{EQUAL_HDR_ULP} float16 step of its HDR image; with the G-buffer on compute, the 8-bit "
                      "image only (app/bench/screen.py says why).", "",
                  *fastest_lines(rows)]


def _cpu_tables(doc: dict) -> list[str]:
    if not doc["cpu"]:
        return []
    out = _section("CPU time per frame (Python + driver, GPU waits excluded)", "particles>", "frame ms [p10–p90]>",
                   "particle update>", "upload>", "sort>", "PSM volume fit>", "rest>", "Python ms (cProfile)>",
                   "Python calls>", "moderngl calls>")
    parts = ("cpu.particles_at", "cpu.upload", "cpu.sort", "cpu.psm_fit", "cpu.rest")
    out += [_row(c["particles"], _spread(c["frame"]), *(fmt_ms(c["parts"].get(k, {}).get("median_ms")) for k in parts),
                 fmt_ms(c.get("python_ms")), fmt(c.get("python_calls"), ".0f"), fmt(c.get("gl_calls_total"), ".0f"))
            for c in doc["cpu"]]
    out += ["", "Targets (issue 12): at most 0.8 ms per frame at 8K and 1.0 ms at 1M particles, flat in the count. "
            "Python ms: own time outside moderngl under cProfile (Python calls: its function calls); "
            "moderngl calls per frame by kind "
            "(app/bench/cpu_profile.py), and the costliest functions (cProfile, own time per frame):", ""]
    for c in doc["cpu"]:
        top = ", ".join(f"`{p['function']}` {p['own_ms_per_frame']:.2f} ms" for p in c["profile"][:4])
        calls = ", ".join(f"{kind} {n:g}" for kind, n in (c.get("gl_calls") or {}).items())
        out.append(f"- {c['particles']} particles: {top or '—'}" + (f"; calls: {calls}" if calls else ""))
        if c["per_particle_python_calls"]:
            out.append(f"  - **per-particle Python calls**: {', '.join(c['per_particle_python_calls'])}")
    return out


def _technique_table(doc: dict) -> list[str]:
    """Every particle-shadow technique of the psm suite (issue 15): GPU ms, memory and error per
    scene, sorted by memory within a scene (the Pareto plots draw the same rows)."""
    rows = [c for c in doc["configs"] if c["suite"] == "psm" and c["settings"]["psm.mode"] in ("fom", "moments")]
    if not rows:
        return []
    others = [c for c in doc["configs"] if c["suite"] == "psm" and c["settings"]["psm.mode"] in ("psm", "external")
              and c["scene"] in {r["scene"] for r in rows}]
    out = _section("Every particle-shadow technique: GPU ms, memory, error (psm suite)", "scene", "technique",
                   "psm.total ms [p10–p90]>", "memory MiB>", "RMSE |T - T_ref|>")
    for c in sorted(rows + others, key=lambda c: (c["scene"], c.get("memory_bytes") or 0)):
        mib = "—" if c.get("memory_bytes") is None else f"{c['memory_bytes'] / (1 << 20):.2f}"
        err = c["accuracy"].get("value")
        out.append(_row(c["scene"], c["label"].removeprefix(c["scene"] + " "), _cell(c, "psm.total"), mib,
                        "—" if err is None else f"{err:.4f}"))
    return out + [""]


def tables_markdown(doc: dict) -> str:
    """The talk's tables side by side with this run's medians, the targets, bandwidth and CPU."""
    out = (_header(doc) + _psm_table(doc) + _psm_variants(doc) + _ssao_tables(doc) + _beyond_l2_table(doc)
           + _normals_table(doc) + _tuning_tables(doc) + _cache_table(doc)
           + _technique_table(doc) + _targets_table(doc) + defaults_table(doc) + _bandwidth_tables(doc) + atomic_rate_tables(doc) + _texture_rate_tables(doc) + fill_rate_tables(doc)
           + _particles_table(doc)
           + particle_paths_table(doc) + _screen_table(doc) + frame_table(doc) + _cpu_tables(doc))
    if doc["notes"]:
        out += ["", "## Notes", ""] + [f"- {n}" for n in doc["notes"]]
    return "\n".join(out) + "\n"


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return f"{v[0]}x{v[1]}"
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


STATS_CELLS = ("median_ms", "p10_ms", "p90_ms", "n")


def _stats_cells(stats: dict) -> dict:
    """A scope's statistics as CSV cells (only the columns the CSV has: a merged row may hold others)."""
    return {k: _csv_value(stats.get(k)) for k in STATS_CELLS if k in stats}


def csv_rows(doc: dict) -> list[dict]:
    rows = []
    for c in doc["configs"]:
        acc = c["accuracy"]
        base = {"config": c["id"], "suite": c["suite"], "scene": c["scene"], "label": c["label"],
                **{k: _csv_value(c["swept"].get(k)) for k in SWEPT_KEYS},
                "error_metric": acc["metric"], "error": _csv_value(acc["value"]), "note": c["note"] or acc["note"]}
        if not c["scopes"]:
            rows.append({**base, "scope": "", "median_ms": "", "p10_ms": "", "p90_ms": "", "n": 0, "gb_per_s": ""})
        for scope, stats in {**c["scopes"], **c["totals"]}.items():
            gbs = c.get("propagate_gb_per_s") if scope == "psm.propagate" else None
            rows.append({**base, "scope": scope, **_stats_cells(stats), "gb_per_s": _csv_value(gbs)})
    for b in doc["bandwidth"]:
        rows.append({"config": b["id"], "suite": "bandwidth", "scene": "", "label": f"copy {b['bytes_copied']} bytes",
                     **{k: "" for k in SWEPT_KEYS}, "scope": b["scope"],
                     **_stats_cells({k: b[k] for k in ("median_ms", "p10_ms", "p90_ms", "n", "gb_per_s")}),
                     "error_metric": "", "error": "", "note": ""})
    for suite, verb, rate, unit in (("texture_rate", "fetch", "g_fetches_per_s", "G fetches/s"),
                                    ("blend_rate", "blend", "g_pixels_per_s", "G pixels/s"),
                                    ("atomic_rate", "atomic add", "g_atomics_per_s", "G atomics/s")):
        for r in doc.get(suite) or []:
            rows.append({"config": r["id"], "suite": suite, "scene": "",
                         "label": f"{verb} {'x'.join(str(v) for v in r['size'])} {r['pattern']}",
                         **{k: "" for k in SWEPT_KEYS}, "scope": r["scope"],
                         **_stats_cells({k: r[k] for k in ("median_ms", "p10_ms", "p90_ms", "n")}),
                         "gb_per_s": "", "error_metric": "", "error": "", "note": f"{unit}: {_csv_value(r[rate])}"})
    for c in doc["cpu"]:
        base = {"config": c["id"], "suite": "cpu", "scene": c["scene"], "label": f"{c['particles']} particles",
                **{k: _csv_value(c["swept"].get(k)) for k in SWEPT_KEYS}, "gb_per_s": "", "error_metric": "",
                "error": "", "note": "CPU wall time, GPU waits excluded"}
        for scope, stats in {"cpu.frame": c["frame"], **c["parts"]}.items():
            rows.append({**base, "scope": scope, **_stats_cells(stats)})
        if c.get("gl_calls_total") is not None:  # on the frame's row: a count and a profiled time
            rows[-1 - len(c["parts"])]["note"] += (f"; Python {c['python_ms']:.3f} ms under cProfile, "
                                                   f"{c['gl_calls_total']:g} moderngl calls per frame")
    return rows


def write_results(doc: dict, out_dir, plots: bool = True, stream=None, plots_dir=None) -> dict:
    """results.json, results.csv, tables.md and (with matplotlib) PNGs in ``plots_dir``
    (default ``out_dir``/plots)."""
    stream = stream or sys.stderr
    out_dir = Path(out_dir)
    written = {"json": atomic_write_text(out_dir / "results.json", json.dumps(doc, indent=1) + "\n"),
               "csv": None, "tables": None, "plots": []}
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(csv_rows(doc))
    written["csv"] = atomic_write_text(out_dir / "results.csv", buf.getvalue())
    written["tables"] = atomic_write_text(out_dir / "tables.md", tables_markdown(doc))
    fit = doc.get("cache_fit") or {}
    if "r2" in fit:  # kept in app/ssao/cache_fit.json by hand where it predicts (docs/benchmarks.md)
        written["cache_fit"] = atomic_write_text(out_dir / "cache_fit.json", CacheFit.from_dict(fit).to_json())
    if plots:
        paths, note = write_plots(doc, Path(plots_dir) if plots_dir else out_dir / "plots")
        written["plots"] = paths
        if note:
            stream.write(f"psmlab bench: {note}\n")
    return written
