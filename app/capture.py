"""Headless rendering: no window, no display, no imgui (EGL only).

``render_headless`` renders ``render.frames`` frames and returns the renderer and the last
frame with all GPU timings read back; the capture command and the tests build on it.
"""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from app.errors import PsmlabError
from app.fileio import atomic_write_bytes

VIEWS = ("color", "ao", "linear_depth", "normal", "shadow_map")


def render_headless(ctx, scene, settings, debug: bool = False):
    from app.renderer import Renderer

    renderer = Renderer(ctx, scene, settings, debug=debug)
    try:
        frame = None
        for _ in range(settings["render.frames"]):
            frame = renderer.render()
        ctx.finish()
        renderer.timers.drain()
    except BaseException:
        renderer.release()
        raise
    return renderer, frame


def view_array(renderer, frame, view: str) -> np.ndarray:
    """The named buffer as a numpy array, top row first: uint8 RGBA for color, float32 otherwise."""
    if view == "color":
        return renderer.read_color()
    from app.ssao.reference import read_ao, texture_to_array

    if view == "ao":
        return read_ao(frame)
    if view == "linear_depth":
        return texture_to_array(frame["gbuffer.linear_depth"])
    if view == "normal":
        return texture_to_array(frame["gbuffer.normal"])[..., :3]
    if view == "shadow_map":
        return texture_to_array(frame["shadow.depth"])
    raise PsmlabError(f"--view {view!r} is not allowed: expected one of {', '.join(VIEWS)}")


def encode(array: np.ndarray, view: str, path: str) -> bytes:
    """PNG (8-bit sRGB for color, 16-bit grey scaled to the buffer's range otherwise) or .npy."""
    from PIL import Image

    if path.endswith(".npy"):
        buf = io.BytesIO()
        np.save(buf, array)
        return buf.getvalue()
    if not path.lower().endswith(".png"):
        raise PsmlabError(f"--out {path}: expected a .png or .npy file name")
    buf = io.BytesIO()
    if view == "color":
        Image.fromarray(array[..., :3]).save(buf, format="PNG")
    else:
        a = array if array.ndim == 2 else np.linalg.norm(array, axis=-1) / np.sqrt(3)
        if view in ("ao", "shadow_map"):
            scaled = np.clip(a, 0.0, 1.0)  # already in [0, 1]: written as is, exactly
        else:
            hi = float(a.max()) or 1.0
            scaled = np.clip(a / hi, 0.0, 1.0)
        img16 = np.round(scaled * 65535.0).astype(np.uint16)
        Image.fromarray(img16).save(buf, format="PNG")
    return buf.getvalue()


def capture(ctx, scene, settings, out: str, view: str = "color", with_report: bool = False):
    """Render and write ``out``; returns the report (settings, timings, modeled cache) if asked."""
    if view not in VIEWS:
        raise PsmlabError(f"--view {view!r} is not allowed: expected one of {', '.join(VIEWS)}")
    renderer, frame = render_headless(ctx, scene, settings)
    try:
        data = encode(view_array(renderer, frame, view), view, out)
        atomic_write_bytes(out, data)
        return report(renderer, frame, renderer.resolved_settings()) if with_report else None
    finally:
        renderer.release()


def report(renderer, frame, settings) -> dict:
    from app.gpu.context import describe

    return {
        "device": describe(renderer.ctx),
        "settings": {k: _jsonable(v) for k, v in settings.as_dict().items()},
        # every auto setting as it ran on this GPU, and where the value came from (app/profile.py)
        "auto": auto_report(renderer),
        "passes_run": frame.stats.get("passes_run", []),
        # pipelined: a scope holds what the GPU did between its two queries, queued work of an earlier
        # pass included (app/gpu/timers.py); frame_gpu_ms is the frame's own GPU time, first command to last
        "gpu_ms_mode": "alone (the GPU idle before each scope)" if renderer.timers.serialize else
                       "pipelined (a scope holds queued work still running when it begins)",
        "frame_gpu_ms": renderer.timers.frame_summary()["last"],
        "untimed_ms": renderer.timers.untimed_ms(),
        "gpu_ms": {row["pass"]: row["last"] for row in renderer.timings()},
        "gpu_ms_mean": {row["pass"]: row["mean"] for row in renderer.timings()},
        "cpu_frame_ms": list(renderer.timers.cpu_ms)[-1] if renderer.timers.cpu_ms else None,
        "stats": {k: _jsonable(v) for k, v in frame.stats.items() if k != "passes_run"},
        # what the frame lost that the image does not say (issue 36: the talk's RGBA8 blending)
        "warnings": [frame.stats[k] for k in ("psm.precision_loss",) if k in frame.stats],
        "modeled_texture_cache_hit_rate": modeled_cache(settings),
    }


def auto_report(renderer) -> dict:
    """{"profile": which device profile auto read, "resolved": {key: {"value", "from"}}} of the
    settings that are auto (``from``: this GPU's profile, a profile of its kind, or the reference)."""
    res = renderer.resolution
    return {"profile": str(res.profile.path) if res.profile is not None and res.profile.path else None,
            "rule": res.describe(), "problems": list(res.problems),
            "resolved": {k: {"value": _jsonable(v), "from": origin} for k, (v, origin) in renderer.auto_choices().items()}}


def modeled_cache(settings) -> dict:
    """The texture-cache model (app/ssao/cache_model.py) over this capture's SSAO kernel, with
    the cache fitted to a GPU's times (app/ssao/cache_fit.json) where a fit that predicts is
    kept: modeled, not measured (OpenGL exposes no cache counters); no rates without one."""
    from app.ssao.cache_fit import load_fit
    from app.ssao.cache_model import centre_region, modeled_hit_rates
    from app.ssao.params import sample_orders

    w, h = settings["render.size"]
    region = centre_region((w, h))
    fit = load_fit()
    if fit is None:
        return {"note": "no hit rates: no fit of the cache model that predicts (app/ssao/cache_fit.json)",
                "region": list(region)}
    rates = modeled_hit_rates((w, h), settings["ssao.radius_px"], settings["ssao.samples"], region=region,
                              cfg=fit.config(), jitter_tile=settings["ssao.jitter_tile"],
                              order=sample_orders(settings["ssao.sample_order"]))
    return {"note": f"modeled, not measured; {fit.label()}", "region": list(region),
            "by_interleave": {str(n): round(r, 4) for n, r in rates.items()}}


def _jsonable(v):
    if isinstance(v, tuple):
        return list(v)
    if isinstance(v, np.generic):
        return v.item()
    return v


def to_json(d: dict) -> str:
    return json.dumps(d, indent=2, default=_jsonable)
