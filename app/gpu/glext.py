"""GL entry points moderngl has no Python API for, reached through the context's own loader.

Viewport arrays (the PSM coverage optimization draws into two viewports at once, the
talk's D3D11 "2 viewports"). moderngl's ``ctx.viewport`` sets viewport 0 only, and it
re-applies that on framebuffer.use(); call ``set_viewports`` after binding the framebuffer.

Single layers of a texture array as colour attachments (SSAO deinterleaving writes 8 layers
with 8 MRTs): moderngl attaches an array whole (layered); ``attach_layers`` re-points the
attachments of a framebuffer made from that array with glFramebufferTextureLayer.
"""
from __future__ import annotations

import ctypes

import moderngl

from app.errors import GpuError

_PROTO = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_float, ctypes.c_float, ctypes.c_float, ctypes.c_float)
_cache: dict[int, object] = {}


def _viewport_indexed(ctx: moderngl.Context):
    fn = _cache.get(id(ctx))
    if fn is None:
        try:
            addr = ctx.mglo._context.load_opengl_function("glViewportIndexedf")
        except Exception as exc:
            raise GpuError(f"cannot load glViewportIndexedf (viewport arrays): {exc}") from None
        if not addr:
            raise GpuError("this driver has no glViewportIndexedf (viewport arrays, needed by psm.coverage)")
        fn = _cache[id(ctx)] = _PROTO(addr)
    return fn


def set_viewports(ctx: moderngl.Context, viewports) -> None:
    """viewports: [(x, y, w, h), ...] for indices 0, 1, ..."""
    fn = _viewport_indexed(ctx)
    for i, (x, y, w, h) in enumerate(viewports):
        fn(i, float(x), float(y), float(w), float(h))


_LAYER_PROTO = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint, ctypes.c_uint, ctypes.c_int, ctypes.c_int)
_entries: dict[tuple[int, str], object] = {}


def gl_function(ctx: moderngl.Context, name: str, proto, needed_by: str):
    """The GL function ``name`` of this context, loaded once."""
    fn = _entries.get((id(ctx), name))
    if fn is None:
        addr = ctx.mglo._context.load_opengl_function(name)
        if not addr:
            raise GpuError(f"this driver has no {name} (needed by {needed_by})")
        fn = _entries[id(ctx), name] = proto(addr)
    return fn
_GL_FRAMEBUFFER = 0x8D40
_GL_COLOR_ATTACHMENT0 = 0x8CE0


def attach_layers(ctx: moderngl.Context, fbo: moderngl.Framebuffer, array: moderngl.TextureArray, first_layer: int) -> None:
    """Colour attachment i of ``fbo`` (made as ctx.framebuffer([array] * n)) -> layer first_layer + i."""
    fn = gl_function(ctx, "glFramebufferTextureLayer", _LAYER_PROTO, "SSAO deinterleaving")
    fbo.use()
    for i in range(len(fbo.color_attachments)):
        fn(_GL_FRAMEBUFFER, _GL_COLOR_ATTACHMENT0 + i, array.glo, 0, first_layer + i)


_GET_INTEGER_PROTO = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.POINTER(ctypes.c_int))


def get_integer(ctx: moderngl.Context, pname: int) -> int:
    """glGetIntegerv for a limit moderngl's ``ctx.info`` leaves out (e.g. GL_MAX_COMPUTE_SHARED_MEMORY_SIZE)."""
    fn = gl_function(ctx, "glGetIntegerv", _GET_INTEGER_PROTO, "GPU limits")
    value = ctypes.c_int(0)
    fn(pname, ctypes.byref(value))
    return int(value.value)
