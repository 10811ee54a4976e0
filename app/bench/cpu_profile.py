"""The CPU side of a frame (issue 6, item 4): Python and driver time per frame at many particles.

A frame's CPU time is the renderer's own measure (``timers.cpu_ms``: wall time of
``Renderer.render``). GPU waits are kept out of it: timer queries are off (no query read can
block) and ``ctx.finish()`` runs between frames, outside the measure, so every frame starts
with the GPU idle. The breakdown wraps, for the measured frames only, the functions that touch
every particle on the CPU: the numpy particles (``ParticleSystem.at``, which runs only when a
pass asks for ``frame.particles``' arrays: app/particles/lazy.py); "upload", the CPU side of the
GPU particle update (``ParticleSimulation.run``: the time written and one dispatch per chunk,
since the renderer's simulate step computes the particles on the GPU); the back-to-front sort
and the PSM's volume fit (on the GPU since issue 12: what is left of them on the CPU is their
dispatch calls, ``GpuSort.sort`` and ``GpuVolumeFit.fit``; the external map's CPU fit). "rest"
is the frame minus those. Each row also says in how many measured frames a pass asked for the
numpy particles (``numpy_particles_frames``).

A cProfile of a few more frames (``frame_profile``) gives what the frame's CPU time is made of
on any GPU, since on llvmpipe the driver runs the GPU's work inside the GL calls and the wall
time says little (issue 12, item 4):
  ``python_ms``   own time per frame of everything outside moderngl (psmlab, numpy, the
                  standard library), under cProfile (which slows Python, so an upper bound),
                  of the median profiled frame; ``python_calls``, the function calls outside
                  moderngl per frame, says the same without a clock;
  ``gl_calls``    moderngl API calls per frame by kind (``Framebuffer.use``,
                  ``ComputeShader.run``, ``Context.memory_barrier``, ``Uniform.write`` ...):
                  calls into moderngl's Python layer, or straight into its C objects
                  (``mgl.*``), made from outside moderngl, plus the raw GL entry points of
                  app/gpu/glext.py (``glext.*``). Each is at least one GL call, so their total
                  times the driver's cost per call is the rest of the frame;
  ``top``         the costliest functions by own time, and any function called about once per
                  particle (a per-particle Python loop).
The same ``python_ms`` and ``gl_calls`` at 8K and 1M particles is what "flat in the count" means.
"""
from __future__ import annotations

import cProfile
import gc
import importlib
import inspect
import pstats
import re
import time
from collections import defaultdict
from contextlib import ExitStack, contextmanager
from functools import cache
from pathlib import Path

import _moderngl
import moderngl
import numpy as np

from app.bench.configs import Config, plain_settings, swept_values
from app.bench.stats import percentiles
from app.renderer import Renderer

# (module, attribute, scope): module-level functions the passes call by name, or methods
# ("Class.method") of a class whose instances the passes hold.
MODULE_PARTS = (("app.particles.sort", "GpuSort.sort", "cpu.sort"),
                ("app.particles.fit", "GpuVolumeFit.fit", "cpu.psm_fit"))
# Fixed settings of the CPU suite: the default pipeline at a modest image size.
CPU_FIXED = {"render.size": (640, 360)}
CPU_FIXED_QUICK = {"render.size": (160, 90), "psm.resolution": 64, "psm.depth": 64}


class Stopwatch:
    """Accumulates the wall time of wrapped callables, per name, until ``reset``."""

    def __init__(self):
        self.ms = defaultdict(float)

    def reset(self):
        self.ms.clear()

    def wrap(self, name, fn):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.ms[name] += (time.perf_counter() - t0) * 1e3

        return timed


@contextmanager
def patched(obj, attr, value):
    """Set ``obj.attr`` for the block; restore it (or remove an instance attribute) after."""
    own = attr in getattr(obj, "__dict__", {})
    old = getattr(obj, attr)
    setattr(obj, attr, value)
    try:
        yield
    finally:
        if own:
            setattr(obj, attr, old)
        else:
            delattr(obj, attr)


def measure_cpu(ctx, scene, settings, frames: int, warmup: int, profile_frames: int = 0) -> dict:
    """{'frame': [ms...], 'parts': {scope: [ms...]}, 'profile': [...]} for ``frames`` frames."""
    renderer = Renderer(ctx, scene, settings, timers=False)
    try:
        for _ in range(max(warmup, 1)):
            renderer.render()
            ctx.finish()
        watch = Stopwatch()
        targets = [(renderer.particle_system(), "at", "cpu.particles_at"),
                   (renderer.simulation, "run", "cpu.upload")]
        for module_name, attr, scope in MODULE_PARTS:
            try:
                module = importlib.import_module(module_name)
            except ImportError:
                continue
            owner, _, name = attr.rpartition(".")
            obj = getattr(module, owner, None) if owner else module
            if obj is not None and hasattr(obj, name):
                targets.append((obj, name, scope))
        names = [scope for _, _, scope in targets]
        frame_ms, parts, evaluated = [], {name: [] for name in names + ["cpu.rest"]}, 0
        with ExitStack() as stack:
            for obj, attr, scope in targets:
                stack.enter_context(patched(obj, attr, watch.wrap(scope, getattr(obj, attr))))
            for _ in range(frames):
                watch.reset()
                frame = renderer.render()
                evaluated += bool(frame.stats.get("particles.cpu_evaluated"))
                total = renderer.timers.cpu_ms[-1]
                ctx.finish()  # outside the measure: the next frame starts with the GPU idle
                frame_ms.append(total)
                for name in names:
                    parts[name].append(watch.ms.get(name, 0.0))
                parts["cpu.rest"].append(total - sum(watch.ms.get(n, 0.0) for n in names))
        profiled = frame_profile(renderer, ctx, profile_frames) if profile_frames else {}
    finally:
        renderer.release()
    return {"frame": frame_ms, "parts": parts, "profile": profiled.get("top", []),
            "python_ms": profiled.get("python_ms"), "python_calls": profiled.get("python_calls"),
            "gl_calls": profiled.get("gl_calls", {}),
            "numpy_particles_frames": evaluated}


def profile_stats(renderer, ctx, frames: int) -> list[dict]:
    """pstats' table of each of ``frames`` frames of ``renderer``: (file, line, name) ->
    (primitive calls, calls, own s, cumulative s, callers), callers: key -> (calls, primitive, own, cum)."""
    tables = []
    for _ in range(frames):
        # Garbage of earlier work (a released renderer's GL objects, whose __del__ runs Python)
        # is collected now, not at whichever allocation inside the profiled frame tips the
        # collector: the frame's calls are then its own, the same from run to run.
        gc.collect()
        prof = cProfile.Profile()
        prof.enable()
        renderer.render()
        prof.disable()
        ctx.finish()  # outside the profile: no GPU wait is in it
        tables.append(pstats.Stats(prof).stats)
    return tables


def frame_profile(renderer, ctx, frames: int) -> dict:
    """{'python_ms', 'gl_calls', 'top'} per frame over ``frames`` frames (see the module doc).
    ``python_ms`` is the median frame's: a frame that another process preempted charges the
    wait to whichever function was running."""
    tables = profile_stats(renderer, ctx, frames)
    outside = [sum(tt for key, (_cc, _nc, tt, _ct, _callers) in t.items() if not _in_moderngl(key)) for t in tables]
    merged = _merged(tables)
    python_calls = sum(nc for key, (_cc, nc, _tt, _ct, _callers) in merged.items() if not _in_moderngl(key))
    return {"python_ms": float(np.median(outside)) * 1e3, "python_calls": python_calls / frames,
            "gl_calls": gl_calls(merged, frames), "top": top_functions(merged, frames)}


def _merged(tables: list[dict]) -> dict:
    """One pstats table of several (calls and times added, callers' too)."""
    out = {}
    for table in tables:
        for key, (cc, nc, tt, ct, callers) in table.items():
            if key not in out:
                out[key] = (cc, nc, tt, ct, dict(callers))
                continue
            occ, onc, ott, oct_, ocallers = out[key]
            for caller, c in callers.items():
                old = ocallers.get(caller)
                ocallers[caller] = c if old is None else tuple(a + b for a, b in zip(old, c))
            out[key] = (occ + cc, onc + nc, ott + tt, oct_ + ct, ocallers)
    return out


def gl_calls(stats: dict, frames: int) -> dict[str, float]:
    """moderngl calls per frame by kind, most first: the calls of moderngl functions (and of
    app/gpu/glext.py's GL entry points) whose caller is not itself one of them."""
    counts = {}
    for key, (_cc, _nc, _tt, _ct, callers) in stats.items():
        kind = gl_kind(key)
        if kind is None:
            continue
        n = sum(c[0] for caller, c in callers.items() if gl_kind(caller) is None and not _in_moderngl(caller))
        if n:
            counts[kind] = counts.get(kind, 0) + n / frames
    return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


_MGL_METHOD = re.compile(r"<(?:method|built-in method) '(\w+)' of 'mgl\.(\w+)' objects>")
# moderngl's Python layer: the package and the _moderngl module beside it (Uniform, Attribute ...)
_MODERNGL_FILES = (str(Path(moderngl.__file__).parent), str(Path(_moderngl.__file__).with_suffix("")))
_GLEXT = str(Path(__file__).resolve().parent.parent / "gpu" / "glext.py")


def _in_moderngl(key) -> bool:
    file, _line, name = key
    return file.startswith(_MODERNGL_FILES) or (file == "~" and _MGL_METHOD.match(name) is not None)


def gl_kind(key) -> str | None:
    """'Class.method' of a moderngl function (``mgl.Class.method`` of its C layer,
    ``glext.function`` of app/gpu/glext.py), or None for any other function."""
    file, line, name = key
    if file == "~":
        m = _MGL_METHOD.match(name)
        return f"mgl.{m.group(2)}.{m.group(1)}" if m else None
    if file.startswith(_MODERNGL_FILES):
        return _moderngl_names().get((file, line), name)
    if file == _GLEXT and not name.startswith("_"):
        return f"glext.{name}"
    return None


@cache
def _moderngl_names() -> dict:
    """(file, first line) -> 'Class.attr' (' = ' for a property's setter) of moderngl's Python layer."""
    names = {}
    for cls_name, cls in {**vars(_moderngl), **vars(moderngl)}.items():
        if not (isinstance(cls, type) and cls.__module__ in ("moderngl", "_moderngl")):
            continue
        for attr, value in vars(cls).items():
            found = [(value.fget, ""), (value.fset, " =")] if isinstance(value, property) else [
                (getattr(value, "__func__", value), "")]
            for fn, suffix in found:
                if inspect.isfunction(fn):
                    names[fn.__code__.co_filename, fn.__code__.co_firstlineno] = f"{cls_name}.{attr}{suffix}"
    return names


def top_functions(stats: dict, frames: int, limit: int = 10) -> list[dict]:
    """The functions with the most own time (cProfile tottime) per frame."""
    top = sorted(stats.items(), key=lambda kv: kv[1][2], reverse=True)[:limit]
    return [{"function": f"{Path(f).name}:{line}({name})", "own_ms_per_frame": tt * 1e3 / frames,
             "cumulative_ms_per_frame": ct * 1e3 / frames, "calls_per_frame": nc / frames}
            for (f, line, name), (_cc, nc, tt, ct, _callers) in top]


def per_particle_calls(renderer_profile: list[dict], particles: int) -> list[str]:
    """Functions called at least once per particle per frame: a per-particle Python loop."""
    if particles < 1000:
        return []
    return [p["function"] for p in renderer_profile if p["calls_per_frame"] >= particles]


def run_cpu_suite(ctx, scenes, counts, frames: int, warmup: int, progress, profile_frames: int = 3,
                  rows: list | None = None) -> list[dict]:
    """One row per particle count: the frame's CPU ms and its parts (percentiles), the profile.
    Each row is appended to ``rows`` as soon as it is measured, so an interrupted run (Ctrl-C,
    SIGTERM at a time limit) keeps the counts it finished, as the GPU suites keep theirs."""
    fixed = CPU_FIXED_QUICK if scenes.args and getattr(scenes.args, "quick", False) else CPU_FIXED
    rows = [] if rows is None else rows
    for i, count in enumerate(counts):
        cfg = Config("cpu", "default", tuple({**fixed, "particles.count": int(count)}.items()))
        settings = scenes.settings(cfg)
        label = f"cpu {count} particles"
        progress.show(label)
        m = measure_cpu(ctx, scenes.scenes["default"], settings, frames, warmup, profile_frames)
        values = settings.as_dict()
        rows.append({
            "id": f"cpu-{i + 1:03d}", "scene": "default", "particles": int(values["particles.count"]),
            "settings": plain_settings(settings), "swept": swept_values(values),
            "frame": percentiles(m["frame"]), "parts": {k: percentiles(v) for k, v in m["parts"].items()},
            "profile": m["profile"],
            # cProfile of the profiled frames: Python own time outside moderngl, moderngl calls by kind
            "python_ms": m["python_ms"], "python_calls": m["python_calls"], "gl_calls": m["gl_calls"],
            "gl_calls_total": sum(m["gl_calls"].values()) if m["gl_calls"] else None,
            # measured frames in which a pass asked for the numpy particles (of len(frame))
            "numpy_particles_frames": m["numpy_particles_frames"],
            "per_particle_python_calls": per_particle_calls(m["profile"], int(values["particles.count"])),
        })
        progress.advance(label)
    return rows
