"""One bench run: the suites in order (the bandwidth and atomics probes and the PSM sweep, the texture-rate
probe and the SSAO sweep, the blend-rate probe and the particles sweep, the screen and
whole-frame sweeps, the CPU suite), with a progress bar, into the results document that results.json holds; Ctrl-C or
SIGTERM keeps what was measured."""
from __future__ import annotations

import datetime as _dt
import sys
import time

from app.bench.accuracy import ParticleResolutionAccuracy, PsmAccuracy, SsaoAccuracy
from app.bench.calibration import fit_document
from app.bench.configs import (QUICK_FRAMES, SERIALIZED_FRAMES, BenchScenes, cpu_counts,
                               expected_work, frame_configs, particle_configs, psm_configs, screen_configs, ssao_configs)
from app.bench.cpu_profile import run_cpu_suite
from app.bench.measure import BenchRun, run_gpu_suite
from app.bench.probes import atomic_rate_probe, bandwidth_probe, blend_rate_probe, texture_rate_probe
from app.bench.screen import ScreenPathAccuracy
from app.bench.progress import Progress
from app.bench.targets import check_targets
from app.gpu.context import describe



# The texture-rate probe's sizes: the talk's 2560x1600 full-res and one of its 4x4 layers.
FETCH_SIZES = ((2560, 1600), (640, 400))
FETCH_SIZES_QUICK = ((128, 80),)
# The blend-rate probe's: the particle targets of issue 16 (1920x1200 at 8K, 1920x1080 at 1M).
BLEND_SIZES = ((1920, 1200), (1920, 1080))
BLEND_SIZES_QUICK = ((97, 61),)
# The atomics probe's: the accumulator of the talk's 256^3 PSM (64 MiB r32ui), as many boxes as
# the dense scene has particles (8K: 18.9M adds, the count of its compute voxelization).
ATOMIC_SIZES, ATOMIC_GROUPS = ((256, 256, 256),), 8192
ATOMIC_SIZES_QUICK, ATOMIC_GROUPS_QUICK = ((64, 64, 8),), 16


def _announce(stream, ctx, counts: dict, probe_sizes, suites, frames: int, warmup: int) -> None:
    probes = {"psm": [f"bandwidth probe ({len(probe_sizes)} sizes)", "atomics probe"], "ssao": ["texture-rate probe"],
              "particles": ["blend-rate probe"]}
    stream.write(f"psmlab bench: {sum(counts.values())} configurations ("
                 + ", ".join(f"{k} {v}" for k, v in counts.items()) + ")"
                 + "".join(f" + {p}" for s in suites for p in probes.get(s, ()))
                 + f"; {warmup} warm-up + {frames} timed frames each on {describe(ctx)['renderer']}\n")
    stream.flush()


def _run_suites(ctx, run: BenchRun, scenes: BenchScenes, suites, probe_sizes, progress: Progress) -> None:
    quick, frames, warmup = run.quick, run.frames, run.warmup
    if "psm" in suites:
        progress.show("bandwidth probe")
        run.bandwidth = bandwidth_probe(ctx, probe_sizes, reps=max(frames, 3), warmup=max(warmup, 1))
        progress.advance("bandwidth probe")
        progress.show("atomics probe")
        run.atomic_rate = atomic_rate_probe(ctx, ATOMIC_SIZES_QUICK if quick else ATOMIC_SIZES,
                                            ATOMIC_GROUPS_QUICK if quick else ATOMIC_GROUPS,
                                            reps=max(frames, 3), warmup=max(warmup, 1))
        progress.advance("atomics probe")
        run_gpu_suite(ctx, "psm", psm_configs(quick), scenes, run, progress, PsmAccuracy(quick))
    if "ssao" in suites:
        progress.show("texture-rate probe")
        run.texture_rate = texture_rate_probe(ctx, FETCH_SIZES_QUICK if quick else FETCH_SIZES,
                                              reps=max(frames, 3), warmup=max(warmup, 1))
        progress.advance("texture-rate probe")
        run_gpu_suite(ctx, "ssao", ssao_configs(quick), scenes, run, progress, SsaoAccuracy())
    if "particles" in suites:
        progress.show("blend-rate probe")
        run.blend_rate = blend_rate_probe(ctx, BLEND_SIZES_QUICK if quick else BLEND_SIZES,
                                          reps=max(frames, 3), warmup=max(warmup, 1))
        progress.advance("blend-rate probe")
        run_gpu_suite(ctx, "particles", particle_configs(quick), scenes, run, progress, ParticleResolutionAccuracy())
    if "screen" in suites:
        run_gpu_suite(ctx, "screen", screen_configs(quick), scenes, run, progress, ScreenPathAccuracy())
    if "frame" in suites:
        run_gpu_suite(ctx, "frame", frame_configs(quick), scenes, run, progress, ParticleResolutionAccuracy(),
                      serialized_frames=QUICK_FRAMES if quick else SERIALIZED_FRAMES)
    if "cpu" in suites:
        cpu_frames = QUICK_FRAMES if quick else 30
        run_cpu_suite(ctx, scenes, cpu_counts(quick), cpu_frames, 1 if quick else 3, progress,
                      profile_frames=1 if quick else 3, rows=run.cpu)


def _cache_fit(ctx, run: BenchRun, stream) -> tuple[dict, list[dict]]:
    """The cache model fitted to this run's AO-step times, and its hit rates where it predicts;
    a time limit (SIGTERM) here keeps the measurements and drops only the fit."""
    stream.write("psmlab bench: fitting the texture-cache model to the AO-step times (app/bench/calibration.py)\n")
    try:
        return fit_document(run.configs, describe(ctx)["renderer"], run.quick)
    except KeyboardInterrupt:
        fit = {"note": "cache model not fitted: interrupted"}
        run.notes.append(fit["note"])
        return fit, []


def run_bench(ctx, args, suites, quick: bool, frames: int, warmup: int, stream=None) -> dict:
    """Run the suites; returns the results document (what results.json holds)."""
    stream = stream or sys.stderr
    scenes = BenchScenes(args)
    run = BenchRun(frames, warmup, quick)
    counts = expected_work(suites, quick)
    probe_sizes = (4 << 20,) if quick else (256 << 20, 16 << 20)
    total = sum(counts.values()) + sum({"psm": 2, "ssao": 1, "particles": 1}.get(s, 0) for s in suites)  # + each probe
    _announce(stream, ctx, counts, probe_sizes, suites, frames, warmup)
    progress = Progress(total, stream)
    t0 = time.perf_counter()
    interrupted = None
    try:
        _run_suites(ctx, run, scenes, suites, probe_sizes, progress)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (a time limit): keep what was measured
        interrupted = f"interrupted after {progress.done} of {total} steps: the results hold only those"
        run.notes.append(interrupted)
    finally:
        progress.close()
    if "ssao" in suites and not interrupted and not getattr(args, "no_fit", False):
        fit, cache = _cache_fit(ctx, run, stream)
    elif "ssao" in suites:  # interrupted (a time limit) or --no-fit: what was measured now, without minutes of fitting
        why = "the run was interrupted" if interrupted else "--no-fit"
        fit, cache = {"note": f"cache model not fitted: {why} (`psmlab bench --merge` fits it from these results)"}, []
    else:
        fit, cache = {}, []
    for missing in {c["accuracy"]["note"] for c in run.configs if c["accuracy"]["value"] is None and c["accuracy"]["note"]}:
        run.notes.append(missing)
    doc = {
        "tool": "psmlab bench",
        "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": " ".join(["psmlab", *sys.argv[1:]]) if sys.argv and sys.argv[0] else "psmlab bench",
        "device": describe(ctx),
        "suites": list(suites),
        "quick": quick,
        "interrupted": interrupted,
        "frames": frames,
        "warmup": warmup,
        "wall_s": round(time.perf_counter() - t0, 2),
        "configs": run.configs,
        "bandwidth": run.bandwidth,
        "texture_rate": run.texture_rate,
        "atomic_rate": run.atomic_rate,
        "blend_rate": run.blend_rate,
        "cpu": run.cpu,
        "cache_fit": fit,
        "cache_model": cache,
        "notes": run.notes,
    }
    doc["targets"] = check_targets(doc)
    return doc
