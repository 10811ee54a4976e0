"""Count the live GL objects of a moderngl context, for leak checks in long-run tests.

moderngl keeps no registry of what it made, so ask the driver: for each object kind, probe
glIs<Kind>(name) for every name below the next one the driver would hand out (found with a
glGen<Kind>/glCreate call, deleted at once). Names are small integers in Mesa and are not
reused right away, so the scan covers every live name. The entry points come from the
context's own loader, as app/gpu/glext.py gets its entry points; the probe binds nothing,
so moderngl's state cache is untouched.
"""
from __future__ import annotations

import ctypes

import moderngl

_IS = ctypes.CFUNCTYPE(ctypes.c_ubyte, ctypes.c_uint)
_GEN = ctypes.CFUNCTYPE(None, ctypes.c_int, ctypes.POINTER(ctypes.c_uint))
_DELETE = ctypes.CFUNCTYPE(None, ctypes.c_int, ctypes.POINTER(ctypes.c_uint))
_CREATE = ctypes.CFUNCTYPE(ctypes.c_uint)
_CREATE_SHADER = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_uint)
_DELETE_ONE = ctypes.CFUNCTYPE(None, ctypes.c_uint)

# kind -> GL name suffix (glIs<X>, glGen<X>s, glDelete<X>s)
KINDS = {
    "texture": "Texture",
    "buffer": "Buffer",
    "framebuffer": "Framebuffer",
    "renderbuffer": "Renderbuffer",
    "vertex_array": "VertexArray",
    "sampler": "Sampler",
    "query": "Query",
}
# Programs and shaders share one namespace, made by glCreateProgram / glCreateShader.
SHADER_KINDS = {"program": "Program", "shader": "Shader"}
_GL_VERTEX_SHADER = 0x8B31
# Names past the driver's next one scanned as well, in case a driver reuses freed names.
SCAN_MARGIN = 256


def gl_loader(ctx: moderngl.Context):
    """fn(name, ctypes prototype) -> the GL entry point ``name`` of ``ctx``, from its own loader."""
    load = ctx.mglo._context.load_opengl_function

    def fn(name, proto):
        addr = load(name)
        if not addr:
            raise RuntimeError(f"the GL driver has no {name}")
        return proto(addr)

    return fn


class GlObjectCounter:
    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        fn = gl_loader(ctx)
        self._is = {k: fn(f"glIs{x}", _IS) for k, x in {**KINDS, **SHADER_KINDS}.items()}
        self._gen = {k: (fn(f"glGen{x}s", _GEN), fn(f"glDelete{x}s", _DELETE)) for k, x in KINDS.items()}
        self._create_program = fn("glCreateProgram", _CREATE)
        self._delete_program = fn("glDeleteProgram", _DELETE_ONE)
        self._create_shader = fn("glCreateShader", _CREATE_SHADER)
        self._delete_shader = fn("glDeleteShader", _DELETE_ONE)

    def _next_name(self, kind: str) -> int:
        if kind in self._gen:
            gen, delete = self._gen[kind]
            name = ctypes.c_uint(0)
            gen(1, ctypes.byref(name))
            delete(1, ctypes.byref(name))
            return name.value
        if kind == "program":
            name = self._create_program()
            self._delete_program(name)
        else:
            name = self._create_shader(_GL_VERTEX_SHADER)
            self._delete_shader(name)
        return name

    def counts(self) -> dict[str, int]:
        """Live objects per kind (shaders still attached to a live program count as shaders)."""
        out = {}
        for kind, is_kind in self._is.items():
            top = self._next_name(kind) + SCAN_MARGIN
            out[kind] = sum(1 for name in range(1, top) if is_kind(name))
        return out

    def total(self) -> int:
        return sum(self.counts().values())


def count_gl_objects(ctx: moderngl.Context) -> dict[str, int]:
    return GlObjectCounter(ctx).counts()


def resident_bytes() -> int:
    """This process's resident set size, from /proc/self/statm (field 2, in pages), after the
    garbage collector and glibc's malloc_trim have handed freed heap pages back to the system:
    what is left is memory still in use, not free blocks that the allocator's arenas keep
    (without the trim one full run read 40.6 MiB of growth over the soak's 500 frames, against its 32)."""
    import ctypes
    import gc
    import os

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: the reading is noisier, not wrong
        pass
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
