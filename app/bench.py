"""psmlab bench: GPU time per pass and accuracy for sweeps of settings (issue 6).

Method. One Renderer per suite; each configuration's settings replace the renderer's (passes
rebuild only what their resource key says). ``warmup`` frames run (shader builds, allocations,
clocks), the timers forget them, then ``frames`` frames run back to back with the non-blocking
timer-query ring (the talk's "non-blocking timestamp queries"); ``ctx.finish()`` and
``timers.drain()`` then read every result. Each scope gives median, p10 and p90 over the
frames; so does the suite total (``psm.total``: per frame, the sum of that frame's ``psm.*``
scopes; ``ssao.total`` likewise; ``gpu.total``: every scope).

Each suite measures only what it is about: the PSM suite turns SSAO off and renders a small
image, so the psm.* passes dominate; the SSAO suite turns particle shadows off and has no
particles. A ``--set KEY=VALUE`` is applied last, over the sweep (sweeping over that key then
collapses; identical configurations are measured once).

Accuracy comes from the references of the PSM and SSAO issues, on the last timed frame:
|T_psm - T_exact| at the documented point set (app/reference/transmittance.py) and |AO - AO_ref|
over the surface pixels (app/ssao/reference.py). Where a reference is missing the result says
so; no number is ever made up.

The bandwidth probe (shaders/bench/copy.comp) copies a storage buffer with the same timer
queries, so PSM propagation's achieved bandwidth is compared with a figure of the same run.
"""
from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app import DEFAULT_SCENE, SCENE_DIR
from app.errors import PsmlabError
from app.commands.common import user_layer
from app.fileio import atomic_write_text
from app.settings import layered_settings

SUITES = ("psm", "ssao", "cpu")
SPARSE_SCENE = SCENE_DIR / "sparse.toml"

DEFAULT_FRAMES = 100
DEFAULT_WARMUP = 20
QUICK_FRAMES = 3
QUICK_WARMUP = 1

# "8K large particles" (the talk's PSM table) on the default scene.
DENSE_PARTICLES = {"particles.count": 8192, "particles.radius": 0.6}
# PSM suite: no SSAO, a small image and shadow map, so the PSM's own passes dominate.
PSM_FIXED = {"ssao.enabled": False, "render.size": (320, 200), "render.shadow_map_size": 512, "psm.keep_local": False,
             "psm.coverage_tiles": 8}  # the talk's mask; FINER_TILES are swept beside it
# SSAO suite: no particles, no particle shadows, no blur (the talk's numbers have none).
SSAO_FIXED = {"psm.mode": "off", "particles.count": 0, "ssao.enabled": True, "ssao.blur": False}
# The talk's configurations (its tables; radius and samples as the H100 prototype's).
TALK_PSM = {"psm.mode": "psm", "psm.resolution": 256, "psm.depth": 256, "psm.format": "rgba8"}
TALK_SSAO = {"ssao.radius_px": 128.0, "ssao.samples": 16}
TALK_SIZES = ((1920, 1200), (2560, 1600))
FINER_TILES = (16, 32)  # psm.coverage_tiles beside the talk's 8

# Columns of results.csv (one row per configuration and scope), in order.
SWEPT_KEYS = ("render.size", "particles.count", "psm.mode", "psm.voxelize", "psm.resolution", "psm.depth",
              "psm.format", "psm.coverage", "psm.coverage_tiles", "psm.clear", "psm.fetch", "ssao.interleave", "ssao.path", "ssao.layer_fetch",
              "ssao.fused_interleave", "ssao.radius_px", "ssao.samples")
CSV_COLUMNS = ("config", "suite", "scene", "label", *SWEPT_KEYS, "scope", "median_ms", "p10_ms", "p90_ms", "n",
               "gb_per_s", "error_metric", "error", "note")


# --- the sweeps ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Config:
    suite: str
    scene: str  # "dense" | "sparse" | "default": see BenchScenes
    overrides: tuple  # ((key, value), ...) over the scene's settings

    @property
    def values(self) -> dict:
        return dict(self.overrides)


def _grid(suite, scene, fixed, axes: dict) -> list[Config]:
    keys = list(axes)
    out = []
    for combo in np.ndindex(*(len(axes[k]) for k in keys)):
        vals = {k: axes[k][i] for k, i in zip(keys, combo)}
        out.append(Config(suite, scene, tuple({**fixed, **vals}.items())))
    return out


def psm_configs(quick: bool) -> list[Config]:
    if quick:
        dense = {**PSM_FIXED, **DENSE_PARTICLES, "particles.count": 1024, "render.size": (96, 60)}
        sparse = {**PSM_FIXED, "render.size": (96, 60)}
        base = {"psm.mode": "psm", "psm.resolution": 64, "psm.depth": 32, "psm.format": "rgba8"}
        return (_grid("psm", "dense", {**dense, **base}, {"psm.voxelize": ("raster", "compute"),
                                                           "psm.coverage": (False, True)})
                + [Config("psm", "sparse", tuple({**sparse, **base, "psm.coverage": True}.items())),
                   Config("psm", "dense", tuple({**dense, "psm.mode": "external", "psm.resolution": 64}.items()))])
    out = []
    for scene, fixed in (("dense", {**PSM_FIXED, **DENSE_PARTICLES}), ("sparse", dict(PSM_FIXED))):
        out += _grid("psm", scene, {**fixed, "psm.mode": "psm"},
                     {"psm.voxelize": ("raster", "compute"), "psm.resolution": (128, 256, 512),
                      "psm.depth": (64, 128, 256), "psm.format": ("rgba8", "optical_depth"),
                      "psm.coverage": (False, True)})
        # Finer coverage masks than the talk's 8x8 (psm.coverage_tiles).
        out += _grid("psm", scene, {**fixed, **TALK_PSM, "psm.coverage": True},
                     {"psm.voxelize": ("raster", "compute"), "psm.coverage_tiles": FINER_TILES})
        out += _grid("psm", scene, {**fixed, "psm.mode": "external"}, {"psm.resolution": (128, 256, 512)})
        # The H100 prototype's clear was a raster clear and dominated: keep that comparison.
        out += _grid("psm", scene, {**fixed, **TALK_PSM, "psm.voxelize": "raster", "psm.clear": "raster"},
                     {"psm.coverage": (False, True)})
    # Where particles fetch their self-shadow (the talk fetches per vertex to save work): the
    # cost shows in the particles pass, at a screen size where particle fill matters.
    out += _grid("psm", "dense", {**PSM_FIXED, **DENSE_PARTICLES, **TALK_PSM, "psm.voxelize": "compute",
                                  "render.size": (1920, 1200)},
                 {"psm.fetch": ("pixel", "particle")})
    return out


def ssao_configs(quick: bool) -> list[Config]:
    if quick:
        return _grid("ssao", "default", {**SSAO_FIXED, "render.size": (128, 80), "ssao.radius_px": 16.0,
                                         "ssao.samples": 8},
                     {"ssao.interleave": (1, 4), "ssao.path": ("raster", "compute")})
    return (_grid("ssao", "default", {**SSAO_FIXED, "ssao.layer_fetch": "texture", "ssao.fused_interleave": False},
                  {"render.size": TALK_SIZES, "ssao.interleave": (1, 2, 4), "ssao.path": ("raster", "compute"),
                   "ssao.radius_px": (32.0, 128.0), "ssao.samples": (8, 16, 32)})
            # The compute AO step reading the layers through storage-buffer loads instead of textures.
            + _grid("ssao", "default", {**SSAO_FIXED, "ssao.path": "compute", "ssao.layer_fetch": "buffer",
                                        "ssao.fused_interleave": False},
                    {"render.size": TALK_SIZES, "ssao.interleave": (2, 4), "ssao.radius_px": (32.0, 128.0),
                     "ssao.samples": (8, 16, 32)})
            # ... and with STEP 3 folded into the AO step's stores.
            + _grid("ssao", "default", {**SSAO_FIXED, "ssao.path": "compute", "ssao.layer_fetch": "texture",
                                        "ssao.fused_interleave": True},
                    {"render.size": TALK_SIZES, "ssao.interleave": (2, 4), "ssao.radius_px": (32.0, 128.0),
                     "ssao.samples": (8, 16, 32)}))


def cpu_counts(quick: bool) -> tuple:
    return (2048,) if quick else (8192, 100_000, 1_000_000)


def label_of(values: dict, suite: str, scene: str) -> str:
    v = values.get
    if suite == "psm":
        if v("psm.mode") == "external":
            return f"{scene} external {v('psm.resolution')}²"
        extra = " coverage" if v("psm.coverage") else ""
        extra += f"{v('psm.coverage_tiles')}²" if v("psm.coverage") and v("psm.coverage_tiles") != 8 else ""
        extra += " raster-clear" if v("psm.clear") == "raster" and v("psm.voxelize") != "compute" else ""
        extra += f" fetch-{v('psm.fetch')}" if v("psm.fetch") else ""
        return f"{scene} {v('psm.resolution')}²x{v('psm.depth')} {v('psm.format')} {v('psm.voxelize')}-voxelize{extra}"
    if suite == "ssao":
        w, h = v("render.size")
        n = v("ssao.interleave")
        mode = "full-res" if n == 1 else f"{n}x{n}"
        variant = v("ssao.path") == "compute" and n > 1
        fetch = " buffer-loads" if variant and v("ssao.layer_fetch") == "buffer" else ""
        fetch += " fused" if variant and v("ssao.fused_interleave") else ""
        return f"{w}x{h} {mode} {v('ssao.path')}{fetch} r{v('ssao.radius_px'):g} s{v('ssao.samples')}"
    return f"{v('particles.count')} particles"


# --- statistics ---------------------------------------------------------------------------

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


# --- terminal progress --------------------------------------------------------------------

class Progress:
    """A plain-text progress bar on stderr (a line per step when stderr is not a terminal)."""

    def __init__(self, total: int, stream=None, width: int = 24):
        self.total = max(int(total), 1)
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.width = width
        self.done = 0
        self.t0 = time.perf_counter()
        self._shown = 0

    def _line(self, label: str) -> str:
        frac = min(self.done / self.total, 1.0)
        fill = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        eta_text = "?" if math.isnan(eta) else f"{eta:.0f}s"
        return f"bench [{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} {elapsed:.0f}s, eta {eta_text}  {label}"

    def show(self, label: str):
        """What is running now (terminal only: a log gets one line per finished step)."""
        if self.tty:
            self._write(self._line(label))

    def advance(self, label: str):
        self.done += 1
        if self.tty:
            self._write(self._line(label))
        else:
            self.stream.write(self._line(label) + "\n")
            self.stream.flush()

    def _write(self, line: str):
        line = line[:150]
        self.stream.write("\r" + line + " " * max(self._shown - len(line), 0))
        self.stream.flush()
        self._shown = len(line)

    def close(self):
        if self.tty and self._shown:
            self.stream.write("\n")
            self.stream.flush()


# --- scenes and settings ------------------------------------------------------------------

class BenchScenes:
    """The scenes of the sweeps and the user's layer (--preset, --set, --time, --size), which
    is applied over every configuration."""

    def __init__(self, args):
        from app.scene import load_scene

        self.args = args
        main = Path(getattr(args, "scene", None) or DEFAULT_SCENE)
        self.scenes = {"default": load_scene(main), "dense": load_scene(main), "sparse": load_scene(SPARSE_SCENE)}

    def settings(self, cfg: Config):
        return layered_settings(self.scenes[cfg.scene].settings, sweep=cfg.values,
                                sweep_where=f"bench {cfg.suite} sweep", **user_layer(self.args))


def _json_value(v):
    if isinstance(v, tuple):
        return list(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _plain_settings(s) -> dict:
    return {k: _json_value(v) for k, v in s.as_dict().items()}


# --- measuring one configuration ----------------------------------------------------------

def timed_frames(renderer, frames: int, warmup: int):
    """Run warm-up frames, then ``frames`` timed frames; returns ({scope: [ms...]}, last frame)."""
    ctx, timers = renderer.ctx, renderer.timers
    for _ in range(warmup):
        renderer.render()
    ctx.finish()
    timers.drain()
    timers.forget()
    frame = None
    for _ in range(frames):
        frame = renderer.render()
    ctx.finish()
    timers.drain()
    return {name: list(timers.stats[name].samples) for name in timers.order}, frame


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
    array = n * n * max(d // 4, 1) * (8 if values["psm.format"] == "optical_depth" else 4)
    if values.get("psm.voxelize") == "compute":
        return n * n * d * 4 + array
    return 2 * array


# --- accuracy -----------------------------------------------------------------------------

class PsmAccuracy:
    """|T_psm - T_exact| (RMSE over the reference point set) of a frame; the reference is
    computed once per particle set and light."""

    metric = "transmittance_rmse"

    def __init__(self, quick: bool):
        self.quick = quick
        self._cache = {}
        try:
            from app.reference import transmittance
            from app.shadows.sampling import sample_points
        except ImportError as exc:
            self.module, self.missing = None, f"no PSM error: app/reference/transmittance.py is missing ({exc})"
        else:
            self.module, self.missing = transmittance, None
            self.sample_points = sample_points

    def __call__(self, renderer, frame) -> dict:
        if self.module is None:
            return {"metric": self.metric, "value": None, "note": self.missing}
        if frame.settings["psm.mode"] == "off":
            return {"metric": self.metric, "value": None, "note": "psm.mode=off: nothing to compare"}
        ref = self.module
        particles = frame.particles
        key = (id(renderer.scene), particles.position.tobytes(), particles.radius.tobytes(),
               particles.alpha.tobytes(), frame.light_dir.tobytes())
        if key not in self._cache:
            sizes = {"n_cloud": 256, "grid": 12} if self.quick else {"n_cloud": 2048, "grid": 40}
            ps = ref.reference_points(renderer.scene, particles, frame.light_dir, **sizes)
            exact = ref.reference_transmittance(particles.position, particles.radius, particles.alpha,
                                                frame.light_dir, ps.points)
            self._cache = {key: (ps, exact)}  # one scene at a time: keep memory flat
        ps, exact = self._cache[key]
        approx = self.sample_points(renderer, ps.points)
        detail = {name: ref.error_metrics(approx[sel], exact[sel])
                  for name, sel in (("cloud", ps.subset == "cloud"), ("receivers", ps.subset == "receivers"))}
        total = ref.error_metrics(approx, exact)
        return {"metric": self.metric, "value": total["rmse"], "p99": total["p99"], "max": total["max"],
                "points": total["n"], "subsets": detail, "note": ""}


class SsaoAccuracy:
    """Mean |AO - AO_ref| over the surface pixels of a frame; the reference (full-res,
    unjittered, many samples) is computed once per size, radius and intensity."""

    metric = "ao_mean_abs"

    def __init__(self):
        self._cache = {}
        try:
            from app.ssao import reference as ao
        except ImportError as exc:
            self.module, self.missing = None, f"no SSAO error: app/ssao/reference.py is missing ({exc})"
        else:
            self.module, self.missing = ao, None

    def __call__(self, renderer, frame) -> dict:
        if self.module is None:
            return {"metric": self.metric, "value": None, "note": self.missing}
        ref = self.module
        s = frame.settings
        if not s["ssao.enabled"]:
            return {"metric": self.metric, "value": None, "note": "ssao.enabled=false: nothing to compare"}
        ao = ref.read_ao(frame)  # before the reference overwrites the pass's output
        mask = ref.surface_mask(frame)
        key = (id(renderer.scene), tuple(frame.size), float(s["ssao.radius_px"]), float(s["ssao.intensity"]))
        if key not in self._cache:
            exact = ref.reference_ao(renderer.pass_named("ssao"), frame, float(s["ssao.radius_px"]),
                                     intensity=float(s["ssao.intensity"]))
            self._cache = {k: v for k, v in self._cache.items() if k[1] == key[1]}  # one size at a time
            self._cache[key] = exact
        mean_abs, p99 = ref.ao_errors(ao, self._cache[key], mask)
        return {"metric": self.metric, "value": mean_abs, "p99": p99, "pixels": int(mask.sum()), "note": ""}


# --- the suites ---------------------------------------------------------------------------

@dataclass
class BenchRun:
    frames: int
    warmup: int
    quick: bool
    configs: list = field(default_factory=list)  # result dicts
    bandwidth: list = field(default_factory=list)
    cpu: list = field(default_factory=list)
    notes: list = field(default_factory=list)


def new_row(cfg: Config, settings, scene, index: int) -> dict:
    """The result of one configuration, before it is measured."""
    values = settings.as_dict()
    return {"id": f"{cfg.suite}-{index:03d}", "suite": cfg.suite, "scene": cfg.scene, "scene_file": scene.path,
            "label": label_of(values, cfg.suite, cfg.scene), "settings": _plain_settings(settings),
            "swept": {k: _json_value(values[k]) for k in SWEPT_KEYS}, "scopes": {}, "totals": {}, "note": ""}


def add_timings(row: dict, samples: dict) -> None:
    """Per-scope and suite-total statistics of ``samples`` ({scope: [ms...]}) into ``row``; for
    PSM runs where every ray propagates, propagation's achieved bandwidth."""
    suite, values = row["suite"], row["settings"]
    row["scopes"], row["totals"] = scope_rows(samples, suite)
    if suite == "psm" and values["psm.mode"] == "psm" and not values["psm.coverage"]:
        med = row["scopes"].get("psm.propagate", {}).get("median_ms")
        nbytes = propagate_bytes(values)
        row["propagate_bytes"] = nbytes
        row["propagate_gb_per_s"] = nbytes / (med * 1e-3) / 1e9 if med else None


def run_gpu_suite(ctx, suite: str, configs: list, scenes: BenchScenes, run: BenchRun, progress: Progress,
                  accuracy) -> None:
    import moderngl

    from app.renderer import Renderer

    renderer = None
    seen = set()
    try:
        for cfg in configs:
            settings = scenes.settings(cfg)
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
                row["passes_run"] = list(frame.stats.get("passes_run", []))
                row["memory_bytes"] = frame.stats.get("psm.memory_bytes")
                row["accuracy"] = _measure_accuracy(accuracy, renderer, frame)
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


def bandwidth_probe(ctx, sizes_bytes, reps: int, warmup: int) -> list[dict]:
    """GB/s of a plain storage-buffer copy (bytes read + bytes written per second)."""
    from app.gpu.programs import ShaderLibrary
    from app.gpu.timers import GpuTimers

    shaders = ShaderLibrary(ctx)
    timers = GpuTimers(ctx)
    out = []
    try:
        program = shaders.compute("bench/copy.comp").program
        local = 256
        for size in sizes_bytes:
            vec4s = int(size) // 16
            src = ctx.buffer(reserve=vec4s * 16)
            dst = ctx.buffer(reserve=vec4s * 16)
            try:
                src.bind_to_storage_buffer(0)
                dst.bind_to_storage_buffer(1)
                program["u_count"].value = vec4s
                groups = min(-(-vec4s // local), 65535)
                name = f"bench.copy_{vec4s * 16 >> 20}MiB" if vec4s * 16 >= 1 << 20 else f"bench.copy_{vec4s * 16}B"
                for i in range(warmup + reps):
                    if i == warmup:
                        ctx.finish()
                        timers.drain()
                        timers.forget()
                    timers.begin_frame()
                    with timers.scope(name):
                        program.run(groups)
                    timers.end_frame()
                ctx.finish()
                timers.drain()
                stats = percentiles(timers.stats[name].samples)
                moved = 2 * vec4s * 16
                med = stats["median_ms"]
                out.append({"id": name, "scope": name, "bytes_copied": vec4s * 16, "bytes_moved": moved, **stats,
                            "gb_per_s": moved / (med * 1e-3) / 1e9 if med else None})
                timers.forget()
            finally:
                src.release()
                dst.release()
    finally:
        timers.release()
        shaders.release()
    return out


def modeled_cache(sizes) -> list[dict]:
    """Modeled texture-cache hit rates of the SSAO depth fetches (app/ssao/cache_model.py:
    a model, not a measurement; OpenGL exposes no cache counters) at the talk's radius."""
    try:
        from app.ssao.cache_model import modeled_hit_rates
    except ImportError as exc:
        return [{"note": f"no modeled hit rates: app/ssao/cache_model.py is missing ({exc})"}]
    radius, samples = TALK_SSAO["ssao.radius_px"], TALK_SSAO["ssao.samples"]
    return [{"size": list(size), "radius_px": radius, "samples": samples,
             "hit_rates": [{"interleave": n, "hit_rate": float(h)} for n, h in
                           modeled_hit_rates(size, radius_px=radius, samples=samples).items()]}
            for size in sizes]


def expected_work(suites, quick: bool) -> dict:
    counts = {}
    if "psm" in suites:
        counts["psm"] = len(psm_configs(quick))
    if "ssao" in suites:
        counts["ssao"] = len(ssao_configs(quick))
    if "cpu" in suites:
        counts["cpu"] = len(cpu_counts(quick))
    return counts


def run_bench(ctx, args, suites, quick: bool, frames: int, warmup: int, stream=None) -> dict:
    """Run the suites; returns the results document (what results.json holds)."""
    from app.gpu.context import describe

    stream = stream or sys.stderr
    scenes = BenchScenes(args)
    run = BenchRun(frames, warmup, quick)
    counts = expected_work(suites, quick)
    probe_sizes = (4 << 20,) if quick else (256 << 20, 16 << 20)
    total = sum(counts.values()) + (1 if "psm" in suites else 0)
    stream.write(f"psmlab bench: {sum(counts.values())} configurations ("
                 + ", ".join(f"{k} {v}" for k, v in counts.items())
                 + (f") + bandwidth probe ({len(probe_sizes)} sizes)" if "psm" in suites else ")")
                 + f"; {warmup} warm-up + {frames} timed frames each on {describe(ctx)['renderer']}\n")
    stream.flush()
    progress = Progress(total, stream)
    t0 = time.perf_counter()
    interrupted = None
    try:
        if "psm" in suites:
            progress.show("bandwidth probe")
            run.bandwidth = bandwidth_probe(ctx, probe_sizes, reps=max(frames, 3), warmup=max(warmup, 1))
            progress.advance("bandwidth probe")
            run_gpu_suite(ctx, "psm", psm_configs(quick), scenes, run, progress, PsmAccuracy(quick))
        if "ssao" in suites:
            run_gpu_suite(ctx, "ssao", ssao_configs(quick), scenes, run, progress, SsaoAccuracy())
        if "cpu" in suites:
            from app.cpu_profile import run_cpu_suite

            cpu_frames = QUICK_FRAMES if quick else 30
            run.cpu = run_cpu_suite(ctx, scenes, cpu_counts(quick), cpu_frames, 1 if quick else 3, progress,
                                    profile_frames=1 if quick else 3)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (a time limit): keep what was measured
        interrupted = f"interrupted after {progress.done} of {total} steps: the results hold only those"
        run.notes.append(interrupted)
    finally:
        progress.close()
    cache = modeled_cache(TALK_SIZES if not quick else ((128, 80),)) if "ssao" in suites else []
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
        "cpu": run.cpu,
        "cache_model": cache,
        "notes": run.notes,
    }
    doc["targets"] = check_targets(doc)
    return doc


# --- lookups, targets, tables -------------------------------------------------------------

def find_config(doc: dict, suite: str, scene: str | None = None, **swept) -> dict | None:
    """The first measured configuration of ``suite`` (and ``scene``) whose settings match."""
    want = {k.replace("__", "."): _json_value(v) for k, v in swept.items()}
    for c in doc["configs"]:
        if c["suite"] != suite or (scene is not None and c["scene"] != scene) or not c.get("scopes"):
            continue
        if all(c["settings"].get(k) == v for k, v in want.items()):
            return c
    return None


def scope_ms(cfg: dict | None, scope: str) -> float | None:
    if cfg is None:
        return None
    stats = cfg["scopes"].get(scope) or cfg["totals"].get(scope) or {}
    return stats.get("median_ms")


def _psm_talk(doc, scene, coverage, voxelize="compute", **extra):
    want = {**{k.replace(".", "__"): v for k, v in TALK_PSM.items()}, "psm__coverage": coverage,
            "psm__voxelize": voxelize, "psm__coverage_tiles": 8, **extra}
    if voxelize == "raster" and "psm__clear" not in extra:
        want["psm__clear"] = "compute"
    return find_config(doc, "psm", scene, **want)


def _ssao(doc, size, interleave, path, layer_fetch="texture", fused=False):
    variant = path == "compute" and interleave > 1
    return find_config(doc, "ssao", "default", render__size=size, ssao__interleave=interleave, ssao__path=path,
                       ssao__layer_fetch=layer_fetch if variant else "texture",
                       ssao__fused_interleave=fused if variant else False,
                       ssao__radius_px=TALK_SSAO["ssao.radius_px"], ssao__samples=TALK_SSAO["ssao.samples"])


def schema_default(key: str):
    """A setting's default: the targets are judged on what a user gets without --set."""
    from app.settings import SCHEMA_BY_KEY

    return SCHEMA_BY_KEY[key].default


def _ratio(a, b):
    return a / b if a is not None and b else None


def check_targets(doc: dict) -> list[dict]:
    """The issue's performance targets, each from figures of this run (medians)."""
    rows = []

    def limit(name, cfg, scope, most_ms, baseline_text):
        ms = scope_ms(cfg, scope)
        rows.append({"target": name, "goal": f"<= {most_ms:g} ms", "measured": ms, "unit": "ms",
                     "baseline": baseline_text, "ratio": _ratio(most_ms, ms),
                     "met": None if ms is None else ms <= most_ms, "config": cfg["label"] if cfg else None})

    def speedup(name, slow_cfg, fast_cfg, scope, least, baseline_text):
        slow, fast = scope_ms(slow_cfg, scope), scope_ms(fast_cfg, scope)
        r = _ratio(slow, fast)
        rows.append({"target": name, "goal": f">= {least:g}x", "measured": r, "unit": "x",
                     "baseline": f"{baseline_text}; here {_fmt_ms(slow)} -> {_fmt_ms(fast)} ms",
                     "ratio": None if r is None else r / least, "met": None if r is None else r >= least,
                     "config": fast_cfg["label"] if fast_cfg else None})

    for coverage in (False, True):
        raster = _psm_talk(doc, "dense", coverage, "raster")
        limit(f"PSM 256³ 8K large particles, coverage {'on' if coverage else 'off'}: clear + voxelize + propagate",
              _psm_talk(doc, "dense", coverage), "psm.total", 0.15,
              f"talk GTX 680: {0.50 if coverage else 0.58} ms; naive H100 prototype: 0.52 ms; "
              f"the talk's raster voxelization here: {_fmt_ms(scope_ms(raster, 'psm.total'))} ms")
    limit("PSM 512²x256 8K large particles (coverage on): total",
          _psm_talk(doc, "dense", True, psm__resolution=512), "psm.total", 0.5,
          "talk: 512²x256 as the 'extreme' setting; raster voxelization here: "
          f"{_fmt_ms(scope_ms(_psm_talk(doc, 'dense', True, 'raster', psm__resolution=512), 'psm.total'))} ms")
    tiles = schema_default("psm.coverage_tiles")
    for voxelize in ("compute", "raster"):
        speedup(f"coverage: propagation speed-up on the sparse scene (256³ rgba8, {voxelize} voxelization, "
                f"{tiles}x{tiles} mask)", _psm_talk(doc, "sparse", False, voxelize),
                _psm_talk(doc, "sparse", True, voxelize, psm__coverage_tiles=tiles), "psm.propagate", 1.4, "talk: 1.43x")
        speedup(f"coverage: never slower on the dense scene (256³ rgba8, {voxelize} voxelization, {tiles}x{tiles} "
                "mask, total)", _psm_talk(doc, "dense", False, voxelize),
                _psm_talk(doc, "dense", True, voxelize, psm__coverage_tiles=tiles), "psm.total", 1.0,
                "talk: total 0.58 -> 0.50 ms")
    # Propagation's achieved bandwidth against the DRAM-sized copy of the same run.
    dram = max(doc["bandwidth"], key=lambda b: b["bytes_copied"]) if doc["bandwidth"] else None
    copy_gbs = dram["gb_per_s"] if dram else None
    for voxelize in ("compute", "raster"):
        prop = _psm_talk(doc, "dense", False, voxelize)
        achieved = prop.get("propagate_gb_per_s") if prop else None
        frac = _ratio(achieved, copy_gbs)
        rows.append({"target": f"PSM propagation bandwidth >= 50% of a plain copy's (256³ rgba8, coverage off, "
                               f"{voxelize} voxelization)",
                     "goal": ">= 0.5", "measured": frac, "unit": "fraction",
                     "baseline": f"propagation {_fmt(achieved, '.4g')} GB/s vs copy of "
                                 f"{dram['bytes_copied'] >> 20 if dram else '?'} MiB {_fmt(copy_gbs, '.4g')} GB/s",
                     "ratio": None if frac is None else frac / 0.5, "met": None if frac is None else frac >= 0.5,
                     "config": prop["label"] if prop else None})
    for size, least, talk in (((1920, 1200), 2.0, "talk: 2.0x; gl_ssao 1.93x; naive H100 prototype 1.47x"),
                              ((2560, 1600), 3.0, "talk: 2.9x")):
        speedup(f"SSAO raster {size[0]}x{size[1]}: 4x4 vs full-res jittered (total)", _ssao(doc, size, 1, "raster"),
                _ssao(doc, size, 4, "raster"), "ssao.total", least, talk)
    fetch, fused = schema_default("ssao.layer_fetch"), schema_default("ssao.fused_interleave")
    variant = f"{fetch} loads" + (", fused interleave" if fused else "")
    limit(f"SSAO compute 2560x1600 4x4 ({variant}): deinterleave + AO + interleave",
          _ssao(doc, (2560, 1600), 4, "compute", fetch, fused),
          "ssao.total", 0.15, "H100 prototype: AO step alone 0.089 ms")
    speedup(f"SSAO compute 2560x1600: 4x4 ({variant}) vs full-res jittered (total)",
            _ssao(doc, (2560, 1600), 1, "compute"), _ssao(doc, (2560, 1600), 4, "compute", fetch, fused), "ssao.total", 3.0,
            "H100 prototype: 0.357 ms full-res")
    cpu = next((c for c in doc.get("cpu", []) if c["particles"] == 8192), None)
    frame_ms = cpu["frame"]["median_ms"] if cpu else None
    rows.append({"target": "CPU time per frame at 8K particles (Python + driver)", "goal": "<= 1 ms", "measured": frame_ms,
                 "unit": "ms", "baseline": "the GPU, not Python, should bound the frame",
                 "ratio": _ratio(1.0, frame_ms), "met": None if frame_ms is None else frame_ms <= 1.0,
                 "config": f"default scene, {cpu['settings']['render.size'][0]}x{cpu['settings']['render.size'][1]}" if cpu else None})
    return rows


def _fmt(x, spec=".3f") -> str:
    return "—" if x is None else format(x, spec)


def _pct(x) -> str:
    return "—" if x is None else f"{x:.1%}"


def _fmt_ms(x) -> str:
    return _fmt(x, ".3f")


def _status(met) -> str:
    return "not measured" if met is None else ("met" if met else "**missed**")


def tables_markdown(doc: dict) -> str:
    """The talk's tables side by side with this run's medians, the targets, bandwidth and CPU."""
    dev = doc["device"]
    out = [f"# psmlab bench: the talk's tables, measured", "",
           f"- device: {dev.get('renderer')} ({dev.get('vendor')}, {dev.get('version')})",
           f"- date: {doc['date']}", f"- command: `{doc['command']}`",
           f"- GPU times: median of {doc['frames']} frames after {doc['warmup']} warm-up frames, GL timer queries "
           f"(non-blocking ring), [p10–p90] in brackets" + (" — **quick sweep: not representative**" if doc["quick"] else ""),
           ""]
    # PSM
    out += ["## PSM 256³, 8K large particles", "",
            f"Dense scene: `{_scene_file(doc, 'dense')}` with " + ", ".join(f"{k}={v}" for k, v in DENSE_PARTICLES.items())
            + ", psm.format=rgba8, " + ", ".join(f"{k}={_csv_value(v)}" for k, v in PSM_FIXED.items()) + ".", ""]
    out += ["Columns: the talk's GTX 680 figures; here with the talk's voxelization (geometry shader + "
            "multiplicative blending, psm.voxelize=raster, compute clear) and with psm.voxelize=compute (integer "
            "atomics into an accumulator; its clear is folded into propagation, psm.clear times only the 8x8 mask).", "",
            "| step | talk GTX 680, no opt | raster, coverage off | compute, coverage off "
            "| talk GTX 680, coverage opt | raster, coverage on | compute, coverage on |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    cols = {(cov, vox): _psm_talk(doc, "dense", cov, vox) for cov in (False, True) for vox in ("raster", "compute")}
    for step, scope, t_off, t_on in (("clear", "psm.clear", 0.01, 0.01),
                                      ("render (voxelize)", "psm.voxelize", 0.23, 0.26),
                                      ("propagation", "psm.propagate", 0.33, 0.23),
                                      ("total", "psm.total", 0.58, 0.50)):
        out.append(f"| {step} | {t_off:.2f} | {_cell(cols[False, 'raster'], scope)} | {_cell(cols[False, 'compute'], scope)} "
                   f"| {t_on:.2f} | {_cell(cols[True, 'raster'], scope)} | {_cell(cols[True, 'compute'], scope)} |")
    for scene in ("sparse",):
        for vox in ("raster", "compute"):
            s_off, s_on = _psm_talk(doc, scene, False, vox), _psm_talk(doc, scene, True, vox)
            if s_off or s_on:
                out += ["", f"Sparse scene (`{_scene_file(doc, scene)}`), same settings, psm.voxelize={vox}: propagation "
                            f"{_cell(s_off, 'psm.propagate')} ms without coverage, {_cell(s_on, 'psm.propagate')} ms with "
                            f"({_fmt(_ratio(scope_ms(s_off, 'psm.propagate'), scope_ms(s_on, 'psm.propagate')), '.2f')}x; "
                            "talk: 1.43x)."]
    finer = [(tiles, vox, scene, _psm_talk(doc, scene, True, vox, psm__coverage_tiles=tiles))
             for tiles in FINER_TILES for vox in ("raster", "compute") for scene in ("dense", "sparse")]
    if any(f[3] for f in finer):
        out += ["", "Coverage mask size (psm.coverage_tiles; the talk's is 8), same settings, coverage on: "
                    "propagation / total ms, against coverage off.", "",
                "| voxelize | scene | coverage off | 8x8 (talk) | " + " | ".join(f"{t}x{t}" for t in FINER_TILES) + " |",
                "| --- | --- | ---: | ---: | " + " | ".join("---:" for _ in FINER_TILES) + " |"]
        for vox in ("raster", "compute"):
            for scene in ("dense", "sparse"):
                cells = [_psm_talk(doc, scene, False, vox), _psm_talk(doc, scene, True, vox)]
                cells += [_psm_talk(doc, scene, True, vox, psm__coverage_tiles=t) for t in FINER_TILES]
                out.append(f"| {vox} | {scene} | " + " | ".join(
                    f"{_fmt_ms(scope_ms(c, 'psm.propagate'))} / {_fmt_ms(scope_ms(c, 'psm.total'))}" for c in cells) + " |")
    r_off = _psm_talk(doc, "dense", False, "raster", psm__clear="raster")
    r_on = _psm_talk(doc, "dense", True, "raster", psm__clear="raster")
    if r_off or r_on:
        out += ["", f"Raster voxelization with psm.clear=raster (the naive prototype's): clear {_cell(r_off, 'psm.clear')} / "
                    f"{_cell(r_on, 'psm.clear')} ms, total {_cell(r_off, 'psm.total')} / {_cell(r_on, 'psm.total')} ms "
                    f"(coverage off / on)."]
    # SSAO
    out += ["", "## SSAO: 4x4 interleaved vs full-res jittered", "",
            f"Default scene, {TALK_SSAO['ssao.radius_px']:g} px radius, {TALK_SSAO['ssao.samples']} samples, blur off, "
            "psm.mode=off, no particles. Full-res has a single AO step.", ""]
    talk = {(1920, 1200): (0.12, 1.50, 0.12, 1.74, 3.47), (2560, 1600): (0.21, 2.69, 0.24, 3.14, 9.25)}
    for size in TALK_SIZES:
        w, h = size
        t = talk[size]
        r4, c4, b4, f4 = (_ssao(doc, size, 4, "raster"), _ssao(doc, size, 4, "compute"),
                          _ssao(doc, size, 4, "compute", "buffer"), _ssao(doc, size, 4, "compute", fused=True))
        r1, c1 = _ssao(doc, size, 1, "raster"), _ssao(doc, size, 1, "compute")
        out += [f"### {w}x{h}", "", "| step | talk GTX 680 | here, raster | here, compute | here, compute, buffer loads "
                "| here, compute, fused interleave |", "| --- | ---: | ---: | ---: | ---: | ---: |"]
        for step, scope, tv in (("STEP 1: deinterleave", "ssao.deinterleave", t[0]), ("STEP 2: SSAO", "ssao.ao", t[1]),
                                ("STEP 3: interleave", "ssao.interleave", t[2]), ("4x4 total", "ssao.total", t[3])):
            out.append(f"| {step} | {tv:.2f} | {_cell(r4, scope)} | {_cell(c4, scope)} | {_cell(b4, scope)} "
                       f"| {_cell(f4, scope)} |")
        out.append(f"| full-res jittered | {t[4]:.2f} | {_cell(r1, 'ssao.total')} | {_cell(c1, 'ssao.total')} "
                   f"| {_cell(c1, 'ssao.total')} | {_cell(c1, 'ssao.total')} |")
        sp = [_ratio(scope_ms(full, "ssao.total"), scope_ms(four, "ssao.total"))
              for full, four in ((r1, r4), (c1, c4), (c1, b4), (c1, f4))]
        out += [f"| speed-up | {t[4] / t[3]:.1f}x | " + " | ".join(f"{_fmt(x, '.2f')}x" for x in sp) + " |", ""]
    talk_hits = {(1920, 1200): (0.38, 0.67), (2560, 1600): (0.32, 0.62)}
    cache_rows = [c for c in doc.get("cache_model", []) if "hit_rates" in c]
    if cache_rows:
        out += ["### Texture-cache hit rates: modeled (app/ssao/cache_model.py), beside the talk's measured ones", "",
                "| size | talk non-interleaved | model full-res | model 2x2 | talk 4x4 | model 4x4 |",
                "| --- | ---: | ---: | ---: | ---: | ---: |"]
        for c in cache_rows:
            hits = {h["interleave"]: h["hit_rate"] for h in c["hit_rates"]}
            talk_h = talk_hits.get(tuple(c["size"]))
            t1, t4 = (f"{talk_h[0]:.0%}", f"{talk_h[1]:.0%}") if talk_h else ("—", "—")
            out.append(f"| {c['size'][0]}x{c['size'][1]} | {t1} | {_pct(hits.get(1))} | {_pct(hits.get(2))} | {t4} | "
                       f"{_pct(hits.get(4))} |")
        out.append("")
    out += [c["note"] for c in doc.get("cache_model", []) if "note" in c]
    # Targets
    out += ["## Performance targets (issue 6), from this run", "",
            "| target | goal | measured | status | baseline, for comparison | configuration |", "| --- | --- | ---: | --- | --- | --- |"]
    for t in doc["targets"]:
        unit = {"ms": " ms", "x": "x", "fraction": ""}[t["unit"]]
        out.append(f"| {t['target']} | {t['goal']} | {_fmt(t['measured'], '.3f')}{unit if t['measured'] is not None else ''} | "
                   f"{_status(t['met'])} | {t['baseline']} | {t['config'] or '—'} |")
    # Bandwidth
    if doc["bandwidth"]:
        out += ["", "## Memory bandwidth probe (shaders/bench/copy.comp)", "",
                "| copy | median ms [p10–p90] | GB/s (read + write) |", "| --- | ---: | ---: |"]
        for b in doc["bandwidth"]:
            out.append(f"| {b['bytes_copied'] / (1 << 20):g} MiB | {_fmt_ms(b['median_ms'])} [{_fmt_ms(b['p10_ms'])}–{_fmt_ms(b['p90_ms'])}] | "
                       f"{_fmt(b['gb_per_s'], '.4g')} |")
        props = [c for c in doc["configs"] if c.get("propagate_gb_per_s")]
        if props:
            out += ["", "PSM propagation, coverage off (every ray; bytes: raster voxelization = array read once + written once; compute = accumulator read once + array written once):", "",
                    "| configuration | MiB moved | propagate ms | GB/s |", "| --- | ---: | ---: | ---: |"]
            for c in props:
                out.append(f"| {c['label']} | {c['propagate_bytes'] / (1 << 20):g} | {_cell(c, 'psm.propagate')} | "
                           f"{c['propagate_gb_per_s']:.4g} |")
    # CPU
    if doc["cpu"]:
        out += ["", "## CPU time per frame (Python + driver, GPU waits excluded)", "",
                "| particles | frame ms [p10–p90] | particle update | upload | sort | PSM volume fit | rest |",
                "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for c in doc["cpu"]:
            p = c["parts"]
            out.append(f"| {c['particles']} | {_fmt_ms(c['frame']['median_ms'])} [{_fmt_ms(c['frame']['p10_ms'])}–"
                       f"{_fmt_ms(c['frame']['p90_ms'])}] | " + " | ".join(
                           _fmt_ms(p.get(k, {}).get("median_ms")) for k in ("cpu.particles_at", "cpu.upload", "cpu.sort",
                                                                            "cpu.psm_fit", "cpu.rest")) + " |")
        out += ["", "Target: at most 1 ms per frame at 8K particles. Costliest functions (cProfile, own time per frame):", ""]
        for c in doc["cpu"]:
            top = ", ".join(f"`{p['function']}` {p['own_ms_per_frame']:.2f} ms" for p in c["profile"][:4])
            out.append(f"- {c['particles']} particles: {top or '—'}")
            if c["per_particle_python_calls"]:
                out.append(f"  - **per-particle Python calls**: {', '.join(c['per_particle_python_calls'])}")
    if doc["notes"]:
        out += ["", "## Notes", ""] + [f"- {n}" for n in doc["notes"]]
    return "\n".join(out) + "\n"


def _cell(cfg, scope) -> str:
    if cfg is None:
        return "—"
    stats = cfg["scopes"].get(scope) or cfg["totals"].get(scope)
    if not stats or stats.get("median_ms") is None:
        return "—"
    return f"{stats['median_ms']:.3f} [{stats['p10_ms']:.3f}–{stats['p90_ms']:.3f}]"


def _scene_file(doc, scene) -> str:
    for c in doc["configs"]:
        if c["scene"] == scene:
            try:
                return str(Path(c["scene_file"]).resolve().relative_to(Path(DEFAULT_SCENE).resolve().parents[2]))
            except ValueError:
                return c["scene_file"]
    return "?"


# --- files --------------------------------------------------------------------------------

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
            rows.append({**base, "scope": scope, **{k: _csv_value(v) for k, v in stats.items()}, "gb_per_s": _csv_value(gbs)})
    for b in doc["bandwidth"]:
        rows.append({"config": b["id"], "suite": "bandwidth", "scene": "", "label": f"copy {b['bytes_copied']} bytes",
                     **{k: "" for k in SWEPT_KEYS}, "scope": b["scope"],
                     **{k: _csv_value(b[k]) for k in ("median_ms", "p10_ms", "p90_ms", "n", "gb_per_s")},
                     "error_metric": "", "error": "", "note": ""})
    for c in doc["cpu"]:
        base = {"config": c["id"], "suite": "cpu", "scene": c["scene"], "label": f"{c['particles']} particles",
                **{k: _csv_value(c["swept"].get(k)) for k in SWEPT_KEYS}, "gb_per_s": "", "error_metric": "",
                "error": "", "note": "CPU wall time, GPU waits excluded"}
        for scope, stats in {"cpu.frame": c["frame"], **c["parts"]}.items():
            rows.append({**base, "scope": scope, **{k: _csv_value(v) for k, v in stats.items()}})
    return rows


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return f"{v[0]}x{v[1]}"
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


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
    if plots:
        from app.bench_plots import write_plots

        paths, note = write_plots(doc, Path(plots_dir) if plots_dir else out_dir / "plots")
        written["plots"] = paths
        if note:
            stream.write(f"psmlab bench: {note}\n")
    return written
