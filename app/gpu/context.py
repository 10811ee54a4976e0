"""OpenGL contexts (headless EGL) and the check of every feature psmlab uses.

The check runs once at start, so a missing feature is a clear message, not a crash deep in a
pass.
"""
from __future__ import annotations

import moderngl

from app.errors import GpuError

REQUIRED_VERSION = 450
# (what, how to tell): compute, geometry and layered rendering are core in 4.5; viewport
# arrays and timer queries too, but drivers that claim 4.5 still name the extensions.
REQUIRED_EXTENSIONS = {
    "viewport arrays (coverage optimization)": "GL_ARB_viewport_array",
    "compute shaders (PSM propagation, compute SSAO)": "GL_ARB_compute_shader",
    "image load/store (in-place propagation)": "GL_ARB_shader_image_load_store",
    "timer queries (per-pass GPU timings)": "GL_ARB_timer_query",
}


def create_headless_context() -> moderngl.Context:
    """An EGL context with no window and no display (Mesa llvmpipe in CI, NVIDIA on the GPU machine)."""
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=REQUIRED_VERSION)
    except Exception as exc:  # glcontext raises plain Exceptions with the EGL reason
        raise GpuError(f"cannot create a headless OpenGL {REQUIRED_VERSION // 100}.{REQUIRED_VERSION % 100 // 10} context through EGL: {exc}") from None
    check_capabilities(ctx)
    return ctx


def check_capabilities(ctx: moderngl.Context) -> None:
    missing = []
    if ctx.version_code < REQUIRED_VERSION:
        missing.append(f"OpenGL {REQUIRED_VERSION / 100:.1f} (this context has {ctx.version_code / 100:.1f})")
    exts = ctx.extensions
    # Core in 4.5: only report an extension missing when the version does not cover it either.
    for what, ext in REQUIRED_EXTENSIONS.items():
        if ext not in exts and ctx.version_code < 430:
            missing.append(f"{what} [{ext}]")
    if ctx.info.get("GL_MAX_GEOMETRY_OUTPUT_VERTICES", 0) < 8:
        missing.append("geometry shaders emitting 8 vertices (PSM voxelization)")
    if ctx.info.get("GL_MAX_VIEWPORTS", 0) < 2:
        missing.append("two viewports (coverage optimization)")
    if ctx.info.get("GL_MAX_ARRAY_TEXTURE_LAYERS", 0) < 256:
        missing.append("texture arrays of 256 layers")
    if ctx.info.get("GL_MAX_DRAW_BUFFERS", 0) < 8:
        missing.append("8 draw buffers (SSAO 4x4 deinterleave)")
    if missing:
        renderer = ctx.info.get("GL_RENDERER", "unknown renderer")
        raise GpuError(f"this GPU/driver ({renderer}) lacks what psmlab needs: " + "; ".join(missing))


def describe(ctx: moderngl.Context) -> dict:
    return {
        "renderer": ctx.info.get("GL_RENDERER"),
        "vendor": ctx.info.get("GL_VENDOR"),
        "version": ctx.info.get("GL_VERSION"),
    }
