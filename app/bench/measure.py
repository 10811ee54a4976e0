"""Measuring configurations on the GPU.

One Renderer per suite; each configuration's settings replace the renderer's (passes rebuild
only what their resource key says). ``warmup`` frames run (shader builds, allocations,
clocks), the timers forget them, then ``frames`` frames run back to back with the non-blocking
timer-query ring (the talk's "non-blocking timestamp queries"); ``ctx.finish()`` and
``timers.drain()`` then read every result. Each scope gives median, p10 and p90 over the
frames; so does the suite total (``psm.total``: per frame, the sum of that frame's ``psm.*``
scopes; ``ssao.total`` likewise; ``gpu.total``: every scope; for the particles suite also
``particles.steps``, the sum of the bounds, fit and sort steps). Accuracy (app/bench/accuracy.py)
is measured on the last timed frame. In the suites of COUNTED_SUITES one more frame counts each
raster step's samples passed (``counted_samples``: the fragments it wrote or blended), for the
fill-rate table; after each PSM configuration the voxelization's splats are counted
(``counted_splats``), for the atomic-rate table.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import moderngl

from app.bench.configs import (COUNTED_SUITES, PARTICLE_STEPS, PATH_STEPS, Config, BenchScenes, label_of, plain_settings,
                               swept_values)
from app.bench.stats import frame_sums, percentiles
from app.errors import PsmlabError
from app.gpu.timers import GpuTimers
from app.profile import resolution_for
from app.renderer import Renderer


@dataclass
class BenchRun:
    frames: int
    warmup: int
    quick: bool
    configs: list = field(default_factory=list)  # result dicts
    bandwidth: list = field(default_factory=list)
    texture_rate: list = field(default_factory=list)
    atomic_rate: list = field(default_factory=list)
    blend_rate: list = field(default_factory=list)
    cpu: list = field(default_factory=list)
    notes: list = field(default_factory=list)


def _settle(renderer) -> None:
    """Wait for the GPU, read every pending timer and forget them: what ran before is not timed."""
    renderer.ctx.finish()
    renderer.timers.drain()
    renderer.timers.forget()


def timed_frames(renderer, frames: int, warmup: int):
    """Run warm-up frames, then ``frames`` timed frames; returns ({scope: [ms...]}, last frame)."""
    ctx, timers = renderer.ctx, renderer.timers
    for _ in range(warmup):
        renderer.render()
    _settle(renderer)
    frame = None
    for _ in range(frames):
        frame = renderer.render()
    ctx.finish()
    timers.drain()
    return {name: list(timers.stats[name].samples) for name in timers.order}, frame


def serialized_scopes(renderer, frames: int) -> dict:
    """{scope: percentiles} of ``frames`` frames with the GPU idle before each scope
    (GpuTimers.serialize): what each pass costs alone, beside the pipelined frame's times."""
    ctx, timers = renderer.ctx, renderer.timers
    _settle(renderer)
    timers.serialize = True
    try:
        for _ in range(frames):
            renderer.render()
    finally:
        timers.serialize = False
    ctx.finish()
    timers.drain()
    out = {name: percentiles(timers.stats[name].samples) for name in timers.order}
    timers.forget()
    return out


def counted_samples(renderer) -> dict:
    """{scope: samples passed} of one more frame timed by a counting GpuTimers (count_samples:
    GL_SAMPLES_PASSED beside each timer), the scopes that wrote any: each raster step's
    fragments written or blended, for its fill rate (app/bench/fill_rate.py). A frame of its own,
    so the timed frames carry no extra query."""
    plain = renderer.timers
    counting = renderer.timers = GpuTimers(renderer.ctx, count_samples=True)
    try:
        renderer.render()
        renderer.ctx.finish()
        counting.drain()
        return {name: n for name, n in counting.latest_counts().items() if n > 0}
    finally:
        renderer.timers = plain
        counting.release()


def counted_splats(renderer, frame) -> dict:
    """What the last frame's PSM voxelization splatted, counted on the GPU after it
    (app/shadows/psm/compute.py ``count_splats``), for the atomic-rate table
    (app/bench/atomic_rate.py)."""
    technique = renderer.pass_named("psm").technique
    if technique is None:  # the pass did not run (no particles)
        return {}
    return technique.count_splats(frame["particles.buffer"], int(frame.particles.count))


def scope_rows(samples: dict, suite: str) -> tuple[dict, dict]:
    scopes = {name: percentiles(xs) for name, xs in samples.items()}
    own = [n for n in samples if n.startswith(suite + ".")]
    totals = {f"{suite}.total": percentiles(frame_sums(samples, own)),
              "gpu.total": percentiles(frame_sums(samples, list(samples)))}
    return scopes, totals


def propagate_bytes(values: dict) -> int:
    """Bytes PSM propagation must move when every ray runs (RGBA8: 1 byte per voxel; optical
    depth: RGBA16F, 2 bytes). psm.voxelize=raster: the array in place, read once and written
    once. compute: the r32ui accumulator read once and the array written once; the zeros
    written back to non-empty voxels are not counted (a lower bound, so the GB/s is too)."""
    n, d = values["psm.resolution"], values["psm.depth"]
    array = psm_bytes(values)
    if values.get("psm.voxelize") == "compute":
        return n * n * d * 4 + array
    return 2 * array


def psm_bytes(values: dict) -> int:
    """The PSM array's bytes (its slice layers): what any voxelization must write at least once."""
    n, d = values["psm.resolution"], values["psm.depth"]
    return n * n * max(d // 4, 1) * (8 if values["psm.format"] == "optical_depth" else 4)


def new_row(cfg: Config, settings, scene, index: int) -> dict:
    """The result of one configuration, before it is measured."""
    values = settings.as_dict()
    return {"id": f"{cfg.suite}-{index:03d}", "suite": cfg.suite, "scene": cfg.scene, "scene_file": scene.path,
            "label": label_of(values, cfg.suite, cfg.scene), "settings": plain_settings(settings),
            "swept": swept_values(values), "scopes": {}, "totals": {}, "note": ""}


def add_timings(row: dict, samples: dict) -> None:
    """Per-scope and suite-total statistics of ``samples`` ({scope: [ms...]}) into ``row``; for
    PSM runs where every ray propagates, propagation's achieved bandwidth."""
    suite, values = row["suite"], row["settings"]
    row["scopes"], row["totals"] = scope_rows(samples, suite)
    if suite == "psm" and values["psm.mode"] == "psm":
        row["psm_bytes"] = psm_bytes(values)  # the write-once floor's bytes (app/bench/report.py)
    if suite in ("particles", "frame"):
        row["totals"]["particles.steps"] = percentiles(frame_sums(samples, PARTICLE_STEPS))
        row["totals"]["particles.path"] = percentiles(frame_sums(samples, PATH_STEPS))
    if suite == "frame":
        row["totals"]["frame.without_draw"] = percentiles(frame_sums(samples, [n for n in samples if n not in PATH_STEPS]))
    if suite == "psm" and values["psm.mode"] == "psm" and not values["psm.coverage"] and values["psm.voxelize"] != "binned":
        med = row["scopes"].get("psm.propagate", {}).get("median_ms")
        nbytes = propagate_bytes(values)
        row["propagate_bytes"] = nbytes
        row["propagate_gb_per_s"] = nbytes / (med * 1e-3) / 1e9 if med else None


def run_gpu_suite(ctx, suite: str, configs: list, scenes: BenchScenes, run: BenchRun, progress,
                  accuracy, serialized_frames: int = 0) -> None:
    """Measure ``configs`` in order into ``run.configs``; ``progress`` is told of each. With
    ``serialized_frames``, each row also gets ``scopes_serialized`` (serialized_scopes)."""
    renderer = None
    seen = set()
    try:
        for cfg in configs:
            settings = scenes.settings(cfg, resolution_for(ctx))
            scene = scenes.scenes[cfg.scene]
            fingerprint = (cfg.scene, tuple(sorted((k, str(v)) for k, v in settings.as_dict().items())))
            if fingerprint in seen:  # a --set collapsed this configuration onto an earlier one
                progress.advance(label_of(settings.as_dict(), suite, cfg.scene) + " (same as an earlier one)")
                continue
            seen.add(fingerprint)
            row = new_row(cfg, settings, scene, len(seen))
            progress.show(row["label"])
            try:
                if renderer is None:
                    renderer = Renderer(ctx, scene, settings)
                else:
                    if renderer.scene is not scene:
                        renderer.set_scene(scene)
                    renderer.settings = settings
                samples, frame = timed_frames(renderer, run.frames, run.warmup)
                add_timings(row, samples)
                outer = list(renderer.timers.frame_stats.samples)  # the frames' own GPU time (timestamps)
                if outer:
                    row["totals"]["frame.gpu"] = percentiles(outer)
                row["passes_run"] = list(frame.stats.get("passes_run", []))
                row["memory_bytes"] = frame.stats.get("psm.memory_bytes")
                # the particle paths' own buffers (sort, off-screen targets, tiled bins), by stat name
                row["particles_memory_bytes"] = {k: v for k, v in frame.stats.items()
                                                 if k.startswith("particles.") and k.endswith("_bytes")}
                row["accuracy"] = _measure_accuracy(accuracy, renderer, frame)
                if suite in COUNTED_SUITES:  # after the accuracy, which reads the timed frame's results
                    row["samples"] = counted_samples(renderer)
                if suite == "psm" and settings["psm.mode"] == "psm":
                    row["splats"] = counted_splats(renderer, frame)
                if serialized_frames:
                    row["scopes_serialized"] = serialized_scopes(renderer, serialized_frames)
            except (PsmlabError, moderngl.Error) as exc:  # e.g. a PSM size this GPU cannot hold: say so, go on
                row.update(scopes={}, totals={}, note=f"not measured: {exc}",
                           accuracy={"metric": accuracy.metric, "value": None, "note": ""})
                if renderer is not None:
                    renderer.release()
                    renderer = None
            run.configs.append(row)
            progress.advance(row["label"])
    finally:
        if renderer is not None:
            renderer.release()


def _measure_accuracy(accuracy, renderer, frame) -> dict:
    try:
        return accuracy(renderer, frame)
    except PsmlabError as exc:
        return {"metric": accuracy.metric, "value": None, "note": f"error not measured: {exc}"}
