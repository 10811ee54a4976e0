"""The window's frame rate (issue 12): wall-clock frame intervals of a scripted window run.

``psmlab --frames N --frame-log FILE`` runs the real window (UI drawn, vsync off) for N frames
and writes, atomically, a JSON document: the GL renderer's name, the window and render sizes,
the particle count, every frame's interval in ms (from one ``swap_buffers`` return to the next,
so in steady state max(CPU, GPU) of a frame: the frame rate a user sees) after ``warmup_frames``,
their median / p10 / p90, the frame rate from the median and from the total, and the GPU ms of
each timed scope (the renderer's timer table), the CPU ms of ``Renderer.render`` and the CPU ms
of the viewer's whole frame (``cpu_frame_ms``: scene, views, panels and the UI's draw, up to the
swap, GPU waits inside GL calls included). A frame interval near ``cpu_frame_ms`` says the
window is bound by the CPU, one well above it by the GPU (or the swap).

The first frames compile shaders and fill caches, so the first quarter of the run (at most
WARMUP_FRAMES_MAX) is left out of the statistics but kept in the document.
"""
from __future__ import annotations

import json
import time

from app.bench.stats import percentiles
from app.fileio import atomic_write_text

WARMUP_FRAMES_MAX = 30


def warmup_frames(frames: int) -> int:
    """Frames left out of the statistics: a quarter of the run, at most WARMUP_FRAMES_MAX."""
    return min(WARMUP_FRAMES_MAX, frames // 4)


class FrameLog:
    """Collects the time of each presented frame; ``document`` summarizes them."""

    def __init__(self, frames: int):
        self.frames = int(frames)
        self.warmup = warmup_frames(self.frames)
        self.stamps_s: list[float] = []
        self.cpu_frame_ms: list[float] = []

    def presented(self, now_s: float | None = None, cpu_ms: float | None = None):
        """Call right after each frame's swap_buffers (the scripted run's last frame too), with
        ``cpu_ms`` the CPU time the viewer spent building and submitting that frame."""
        self.stamps_s.append(time.perf_counter() if now_s is None else float(now_s))
        if cpu_ms is not None:
            self.cpu_frame_ms.append(float(cpu_ms))

    def intervals_ms(self) -> list[float]:
        s = self.stamps_s
        return [(b - a) * 1e3 for a, b in zip(s, s[1:])]

    def document(self, renderer, window_size, window_backend: str = "pyglet") -> dict:
        iv = self.intervals_ms()
        kept = iv[self.warmup:]
        stats = percentiles(kept)
        total_s = sum(kept) / 1e3
        info = renderer.ctx.info
        settings = renderer.settings
        cpu = list(renderer.timers.cpu_ms)[-len(kept):] if kept else []
        return {
            "device": info.get("GL_RENDERER"),
            "gl_version": info.get("GL_VERSION"),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "window_backend": window_backend,
            "window_size": list(window_size),
            "render_size": list(settings["render.size"]),
            "particles": int(renderer.last_frame["particles.count"]) if renderer.last_frame else None,
            "frames": self.frames,
            "warmup_frames": self.warmup,
            "frame_ms": iv,
            "frame_ms_stats": stats,
            "fps_from_median": (1e3 / stats["median_ms"]) if stats["median_ms"] else None,
            "fps_mean": (len(kept) / total_s) if total_s > 0 else None,
            "cpu_render_ms": percentiles(cpu),
            # interval i ends at stamp i + 1: the CPU time of the frames the kept intervals end with
            "cpu_frame_ms": percentiles(self.cpu_frame_ms[1:][self.warmup:len(iv)]),
            "gpu_ms": {r["pass"]: r.get("mean") for r in renderer.timings()},
        }

    def write(self, path, renderer, window_size, window_backend: str = "pyglet"):
        doc = self.document(renderer, window_size, window_backend)
        return atomic_write_text(path, json.dumps(doc, indent=1) + "\n")
