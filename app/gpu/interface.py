"""The GPU interface from one source: numbers and parameter blocks that Python and GLSL share.

Each is declared once in Python and reaches GLSL as a generated include:

    CONSTANTS = GlslConstants("ssao/constants.glsl", {"SSAO_GROUP": 8, ...})
    RUN_BLOCK = UniformBlock("ssao/run_block.glsl", "SsaoRun", binding=0, fields=(("u_size", "ivec2"), ...))

and a shader says ``#include "gen/ssao/constants.glsl"`` (app/gpu/programs.py resolves ``gen/``
paths from here, so a driver message points at ``<gen/ssao/constants.glsl>:line``). A
``UniformBlock`` also packs its values in std140 layout; ``BlockBuffer`` owns the GL buffer
of one block and writes it only when the packed bytes change.
"""
from __future__ import annotations

import re
import struct

import numpy as np

from app.errors import ShaderError

GENERATED_PREFIX = "gen/"
# gen/<path> -> GLSL text
_GENERATED: dict[str, str] = {}


def generated_source(rel: str) -> str | None:
    """The text of a generated include (``gen/...``), or None if nothing declared it."""
    return _GENERATED.get(rel.removeprefix(GENERATED_PREFIX)) if rel.startswith(GENERATED_PREFIX) else None


def _register(path: str, text: str) -> None:
    old = _GENERATED.get(path)
    if old is not None and old != text:
        raise ShaderError(f"gen/{path} is declared twice with different contents")
    _GENERATED[path] = text


class GlslConstants:
    """Named numbers (int, float, bool) used by Python code and, as #defines, by GLSL."""

    def __init__(self, path: str, values: dict, doc: str = ""):
        self.path = path
        self.values = dict(values)
        for k in self.values:
            if not re.fullmatch(r"[A-Z][A-Z0-9_]*", k):
                raise ValueError(f"GLSL constant name {k!r}: expected UPPER_CASE")
        lines = [f"// generated from Python ({doc or path}); do not edit"]
        lines += [f"#define {k} {_glsl_literal(v)}" for k, v in self.values.items()]
        _register(path, "\n".join(lines))

    def __getitem__(self, name: str):
        return self.values[name]


def _glsl_literal(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int):
        return str(v) if v >= 0 else f"({v})"
    if isinstance(v, float):
        text = repr(float(v))
        return text if ("." in text or "e" in text) else text + ".0"
    raise TypeError(f"GLSL constant {v!r}: expected int, float or bool")


# type -> (components, base alignment in bytes, numpy dtype); std140 rules (GL 4.5 spec 7.6.2.2)
_TYPES = {
    "float": (1, 4, np.float32), "int": (1, 4, np.int32), "uint": (1, 4, np.uint32), "bool": (1, 4, np.int32),
    "vec2": (2, 8, np.float32), "ivec2": (2, 8, np.int32), "uvec2": (2, 8, np.uint32),
    "vec3": (3, 16, np.float32), "ivec3": (3, 16, np.int32), "uvec3": (3, 16, np.uint32),
    "vec4": (4, 16, np.float32), "ivec4": (4, 16, np.int32), "uvec4": (4, 16, np.uint32),
    "mat4": (16, 16, np.float32),
}
_ARRAY = re.compile(r"^(\w+)\[(\d+)\]$")


class UniformBlock:
    """A std140 uniform block: its GLSL declaration (generated) and its packing (here).

    ``fields`` are (name, glsl type) with types of _TYPES or arrays of them (``ivec4[4]``);
    a mat4 takes the 16 floats of a row-vector-layout numpy matrix as they lie in memory
    (that is GLSL's column-major order, see app/math3d.py).
    """

    def __init__(self, path: str, name: str, binding: int, fields: tuple):
        self.path, self.name, self.binding = path, name, int(binding)
        self.fields = tuple(fields)
        self.layout: dict[str, tuple] = {}  # name -> (offset, type, count, stride)
        offset = 0
        for fname, ftype in self.fields:
            m = _ARRAY.match(ftype)
            base, count = (m.group(1), int(m.group(2))) if m else (ftype, 1)
            if base not in _TYPES:
                raise ValueError(f"uniform block {name}: field {fname} has unsupported type {ftype!r}")
            comps, align, _ = _TYPES[base]
            size = 4 * comps
            if m:
                align = stride = -(-size // 16) * 16
            else:
                stride = size
            offset = -(-offset // align) * align
            self.layout[fname] = (offset, base, count, stride)
            offset += stride * count
        self.size = -(-offset // 16) * 16
        decl = "\n".join(f"    {t.split('[')[0]} {n}{'[' + t.split('[')[1] if '[' in t else ''};" for n, t in self.fields)
        _register(path, f"// generated from Python (app/gpu/interface.py UniformBlock {name}); do not edit\n"
                        f"layout(std140, binding = {self.binding}) uniform {name} {{\n{decl}\n}};")

    def pack(self, values: dict) -> bytes:
        """std140 bytes of ``values`` (every field, no other key). Runs for every block of every
        frame (BlockBuffer compares the bytes), so each field has a packer made once (_packer)."""
        if len(values) != len(self.layout) or not self.layout.keys() >= values.keys():
            missing = [n for n, _ in self.fields if n not in values]
            extra = [k for k in values if k not in self.layout]
            raise KeyError(f"uniform block {self.name}: missing {missing}, unknown {extra}")
        packers = self.__dict__.get("_packers")
        if packers is None:
            packers = self._packers = {name: _packer(*entry) for name, entry in self.layout.items()}
        out = bytearray(self.size)
        for name, value in values.items():
            packers[name](out, value)
        return bytes(out)


def _packer(offset: int, base: str, count: int, stride: int):
    """(out, value) -> writes ``value`` as one field (offset, type, count, stride) into ``out``:
    scalars and single vectors by ``struct`` (the same round-to-nearest float32 as numpy's cast),
    matrices, arrays and what struct refuses (out of float32 range) through numpy."""
    comps, _, dtype = _TYPES[base]
    code = {np.float32: "f", np.int32: "i", np.uint32: "I"}[dtype]
    fmt = struct.Struct(f"<{comps}{code}")

    def by_numpy(out, value):
        data = np.asarray(value, dtype=dtype).reshape(count, comps)
        if stride == 4 * comps:
            out[offset:offset + 4 * comps * count] = data.tobytes()
            return
        for i in range(count):
            out[offset + i * stride: offset + i * stride + 4 * comps] = data[i].tobytes()

    if count > 1 or comps > 4:
        return by_numpy

    def by_struct(out, value):
        try:
            if comps == 1:
                fmt.pack_into(out, offset, value)
            else:
                fmt.pack_into(out, offset, *value)
        except (struct.error, OverflowError, TypeError, ValueError):
            by_numpy(out, value)  # its checks and messages (a wrong length raises there)

    return by_struct


class BlockBuffer:
    """The GL uniform buffer of one block; written only when its packed bytes change.
    ``writes`` / ``bytes_written`` count what reached GL (``BlockBuffer.total_bytes_written``
    over every block of the process): a frame identical to the last writes none."""

    total_bytes_written = 0

    def __init__(self, ctx, block: UniformBlock):
        self.block = block
        self.buffer = ctx.buffer(reserve=block.size, dynamic=True)
        self._bytes = None
        self.writes = self.bytes_written = 0

    def write(self, values: dict) -> None:
        data = self.block.pack(values)
        if data != self._bytes:
            self.buffer.write(data)
            self._bytes = data
            self.writes += 1
            self.bytes_written += len(data)
            BlockBuffer.total_bytes_written += len(data)

    def bind(self) -> None:
        bind_uniform_block(self.buffer, self.block.binding)

    def release(self) -> None:
        self.buffer.release()


# ctx._psmlab_blocks: {binding point: the buffer bound there}, on the context object. Binding
# points are one namespace and every uniform buffer of psmlab is bound through
# bind_uniform_block, so within a frame this is what GL holds; the renderer forgets it when a
# frame starts (code outside psmlab may bind too).
_BOUND = "_psmlab_blocks"


def bind_uniform_block(buffer, binding: int) -> None:
    """``buffer`` at uniform-block ``binding``, unless it is bound there already."""
    bound = buffer.ctx.__dict__.setdefault(_BOUND, {})
    if bound.get(binding) is not buffer:
        buffer.bind_to_uniform_block(binding)
        bound[binding] = buffer


def forget_block_bindings(ctx) -> None:
    """The next bind_uniform_block on ``ctx`` binds, whatever was bound before."""
    ctx.__dict__.pop(_BOUND, None)
