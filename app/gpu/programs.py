"""GLSL programs loaded from ``shaders/``: includes, defines, file:line errors, hot reload.

Each stage lives in its own file (``shaders/shadows/raster_splat/splat.geom`` ...). A line
``#include "common/particle.glsl"`` is replaced by that file (paths relative to
``shaders/``; each file is included once per program). ``gen/...`` paths are the includes
that app/gpu/interface.py generates from Python declarations (constants, uniform blocks).
A program's ``includes`` map renames an include for that program only: the particle-shadow
technique of a frame plugs its GLSL entry point in as ``shadows/technique.glsl`` that way. ``#version 450 core`` and the
program's defines are put first. Driver messages quote lines of the expanded text; they are
mapped back to file:line before they reach the user.

A ProgramHandle keeps the last program that compiled. ``ShaderLibrary.reload_changed()``
rebuilds the handles whose files changed on disk; a failure leaves the old program running
and stores the mapped log in ``handle.error``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import moderngl

from app import SHADER_DIR
from app.errors import ShaderError
from app.gpu.interface import generated_source

GLSL_VERSION = "#version 450 core"
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
# Mesa: "0:12(5): error: ..."; NVIDIA: "0(12) : error C1008: ..."
_LOG_LINE = re.compile(r"^(?P<pre>\s*\d+)(?::(?P<mesa>\d+)\(\d+\)|\((?P<nv>\d+)\))(?P<rest>.*)$")


@dataclass
class Source:
    text: str
    origin: list  # origin[i] = (file, line) of expanded line i+1
    files: set

    def locate(self, line: int) -> str:
        if 1 <= line <= len(self.origin):
            f, n = self.origin[line - 1]
            return f"{f}:{n}"
        return f"<generated>:{line}"


class ShaderLibrary:
    def __init__(self, ctx: moderngl.Context, root: Path = SHADER_DIR):
        self.ctx = ctx
        self.root = Path(root)
        self.handles: dict[tuple, "ProgramHandle"] = {}
        self._mtimes: dict[Path, float] = {}

    # -- source assembly ------------------------------------------------------------------
    def expand(self, rel: str, defines: dict | None = None, includes: dict | None = None) -> Source:
        lines: list[str] = [GLSL_VERSION]
        origin: list = [("<generated>", 1)]
        for k, v in sorted((defines or {}).items()):
            lines.append(f"#define {k} {_define_value(v)}")
            origin.append(("<defines>", len(origin)))
        files: set = set()
        self._append(rel, lines, origin, files, stack=(), includes=includes or {})
        return Source("\n".join(lines) + "\n", origin, files)

    def _append(self, rel, lines, origin, files, stack, includes):
        rel = includes.get(rel, rel)
        generated = generated_source(rel)
        if generated is not None:
            path = Path(f"<{rel}>")
            if path in files:
                return
            files.add(path)
            for n, line in enumerate(generated.splitlines(), start=1):
                lines.append(line)
                origin.append((f"<{rel}>", n))
            return
        if rel.startswith("gen/"):
            raise ShaderError(f"shaders: {rel} is not declared by any Python module (app/gpu/interface.py)")
        path = (self.root / rel).resolve()
        if path in stack:
            chain = " -> ".join(str(p.relative_to(self.root.resolve())) for p in (*stack, path))
            raise ShaderError(f"shaders/{rel}: include cycle ({chain})")
        if path in files:
            return
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:  # a file saved in another encoding is not GLSL we can read
            where = f" (included from {stack[-1].name})" if stack else ""
            why = f"not UTF-8 text ({exc.reason} at byte {exc.start})" if isinstance(exc, UnicodeDecodeError) \
                else exc.strerror or exc
            raise ShaderError(f"shaders/{rel}: cannot read shader{where}: {why}") from None
        files.add(path)
        self._mtimes.setdefault(path, _mtime(path))
        shown = f"shaders/{rel}"
        for n, line in enumerate(text.splitlines(), start=1):
            if line.strip().startswith("#version"):
                continue
            m = _INCLUDE.match(line)
            if m:
                self._append(m.group(1), lines, origin, files, (*stack, path), includes)
                continue
            lines.append(line)
            origin.append((shown, n))

    # -- building ---------------------------------------------------------------------------
    def program(self, vertex: str, fragment: str | None = None, geometry: str | None = None,
                defines: dict | None = None, varyings: tuple = (), includes: dict | None = None) -> "ProgramHandle":
        key = ("raster", vertex, fragment, geometry, _freeze(defines), tuple(varyings), _freeze(includes))
        return self._handle(key, dict(vertex=vertex, fragment=fragment, geometry=geometry,
                                      defines=defines, varyings=tuple(varyings), includes=includes))

    def compute(self, path: str, defines: dict | None = None, includes: dict | None = None) -> "ProgramHandle":
        key = ("compute", path, _freeze(defines), _freeze(includes))
        return self._handle(key, dict(compute=path, defines=defines, includes=includes))

    def _handle(self, key, spec) -> "ProgramHandle":
        h = self.handles.get(key)
        if h is None:
            h = ProgramHandle(self, spec)
            h.program = h.build()  # at start a failure is fatal: there is no last good program
            self.handles[key] = h
        return h

    def reload_changed(self) -> list["ProgramHandle"]:
        """Rebuild programs whose files changed since they were built; returns those rebuilt."""
        changed = {p for p, t in self._mtimes.items() if _mtime(p) != t}
        for p in changed:
            self._mtimes[p] = _mtime(p)
        rebuilt = []
        for h in self.handles.values():
            if h.files & changed:
                h.try_rebuild()
                rebuilt.append(h)
        return rebuilt

    def errors(self) -> list[str]:
        return [h.error for h in self.handles.values() if h.error]

    def release(self):
        for h in self.handles.values():
            if h.program is not None:
                h.program.release()
        self.handles.clear()


@dataclass
class ProgramHandle:
    library: ShaderLibrary
    spec: dict
    program: object = None
    error: str | None = None
    files: set = field(default_factory=set)
    generation: int = 0  # bumps on every successful rebuild (passes re-bind uniforms then)

    def build(self):
        lib, spec = self.library, self.spec
        defines, includes = spec.get("defines"), spec.get("includes")
        if "compute" in spec:
            src = lib.expand(spec["compute"], defines, includes)
            self.files = set(src.files)
            try:
                return lib.ctx.compute_shader(src.text)
            except moderngl.Error as exc:
                raise ShaderError(_map_log(str(exc), {"compute": src}, spec["compute"])) from None
        stages = {}
        for stage in ("vertex", "geometry", "fragment"):
            if spec.get(stage):
                stages[stage] = lib.expand(spec[stage], defines, includes)
        self.files = set().union(*(s.files for s in stages.values()))
        kw = {f"{k}_shader": s.text for k, s in stages.items()}
        if spec.get("varyings"):
            kw["varyings"] = spec["varyings"]
        try:
            return lib.ctx.program(**kw)
        except moderngl.Error as exc:
            names = ", ".join(spec[s] for s in stages)
            raise ShaderError(_map_log(str(exc), stages, names)) from None

    def try_rebuild(self) -> bool:
        try:
            new = self.build()
        except ShaderError as exc:
            self.error = str(exc)
            return False
        old, self.program, self.error = self.program, new, None
        self.generation += 1
        if old is not None:
            old.release()
        return True


def _map_log(log: str, stages: dict, names: str) -> str:
    """Rewrite driver line numbers as file:line through the include map."""
    stage = None
    out = []
    for line in log.splitlines():
        low = line.strip().lower()
        for s in stages:
            if low.startswith(f"{s}_shader") or low.startswith(s):
                stage = s
        m = _LOG_LINE.match(line)
        if m and stage in stages:
            n = int(m.group("mesa") or m.group("nv"))
            out.append(f"{stages[stage].locate(n)}:{m.group('rest')}")
        elif line.strip() and not set(line.strip()) <= set("="):
            out.append(line)
    return f"shader error in {names}:\n" + "\n".join(out)


def _define_value(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)


def _freeze(d):
    return tuple(sorted(d.items())) if d else ()


def _mtime(p: Path) -> float:
    try:
        return p.stat().st_mtime_ns
    except OSError:
        return -1.0
