"""A GL memory-hazard checker: records a frame's commands and reports every read (or write) of
data that an earlier shader wrote incoherently, through a path whose glMemoryBarrier bit was
not issued in between.

OpenGL (4.5 spec 7.13.2) orders SSBO writes, image stores and shader atomics with later
commands only through ``glMemoryBarrier(bits)``, one bit per way the data is read next. Mesa
llvmpipe runs each command to completion, so a missing bit never shows there; on an NVIDIA
GPU it reads stale or half-written data. Use:

    with HazardRecorder(ctx) as rec:
        renderer = Renderer(ctx, scene, settings)   # programs built inside are named
        rec.watch(renderer)                         # hazards name the pass that ran
        renderer.render(); renderer.render()
    assert not rec.hazards, rec.report()

Recorded, by wrapping moderngl's Python classes for the block (class attributes, restored
after): dispatches and draws (ComputeShader.run[_indirect], VertexArray.render[_indirect] /
transform), Context.memory_barrier, buffer and texture transfers (Buffer.read/write/clear/
orphan, Context.copy_buffer, Texture*.read/write/build_mipmaps, with a Buffer as a pixel
buffer), framebuffer clears, reads and copies. At each dispatch or draw the *program's*
active members (moderngl's storage blocks, uniform blocks, sampler and image uniforms, with
their bindings and units read back from GL) say what it uses; tests/gl_hazard_glsl.py says how,
from the final source's ``readonly``/``writeonly``; the buffer or texture behind each binding
is asked of the driver (tests/gl_state.py), which also sees app/gpu/glext.py's raw calls.

Model, per resource (a buffer or a texture, by GL name): an incoherent write (a storage block
or image written by a dispatch or draw) makes every barrier bit pending on it; a barrier clears
its bits on every resource; an access through a path whose bit is pending is a hazard, writes
included (a later shader's atomics, Buffer.write or a framebuffer clear after the store are
ordered by the same bits). Rasterization into attachments and CPU writes are coherent: they
make nothing pending. Accesses whose kind is unknown count as read and write.
"""
from __future__ import annotations

import inspect
import sys
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

import _moderngl
import moderngl

from app.bench.cpu_profile import patched
from app.gpu import programs as programs_module
from app.gpu.timers import GpuTimers
from gl_hazard_glsl import BOTH, IMAGE_FORMATS, READ, WRITE, declared_access, declared_image_formats
from gl_sampling import sampler_mismatch
from gl_state import IMAGE_TYPES, SAMPLER_TARGETS, BINDING_BUFFER, GlState

BITS = {
    "VERTEX_ATTRIB_ARRAY_BARRIER_BIT": moderngl.VERTEX_ATTRIB_ARRAY_BARRIER_BIT,
    "ELEMENT_ARRAY_BARRIER_BIT": moderngl.ELEMENT_ARRAY_BARRIER_BIT,
    "UNIFORM_BARRIER_BIT": moderngl.UNIFORM_BARRIER_BIT,
    "TEXTURE_FETCH_BARRIER_BIT": moderngl.TEXTURE_FETCH_BARRIER_BIT,
    "SHADER_IMAGE_ACCESS_BARRIER_BIT": moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT,
    "COMMAND_BARRIER_BIT": moderngl.COMMAND_BARRIER_BIT,
    "PIXEL_BUFFER_BARRIER_BIT": moderngl.PIXEL_BUFFER_BARRIER_BIT,
    "TEXTURE_UPDATE_BARRIER_BIT": moderngl.TEXTURE_UPDATE_BARRIER_BIT,
    "BUFFER_UPDATE_BARRIER_BIT": moderngl.BUFFER_UPDATE_BARRIER_BIT,
    "FRAMEBUFFER_BARRIER_BIT": moderngl.FRAMEBUFFER_BARRIER_BIT,
    "TRANSFORM_FEEDBACK_BARRIER_BIT": moderngl.TRANSFORM_FEEDBACK_BARRIER_BIT,
    "ATOMIC_COUNTER_BARRIER_BIT": moderngl.ATOMIC_COUNTER_BARRIER_BIT,
    "SHADER_STORAGE_BARRIER_BIT": moderngl.SHADER_STORAGE_BARRIER_BIT,
}
BIT_NAMES = {v: k for k, v in BITS.items()}
SSBO, ATTRIB, ELEMENT, UNIFORM = (BITS[k] for k in ("SHADER_STORAGE_BARRIER_BIT", "VERTEX_ATTRIB_ARRAY_BARRIER_BIT",
                                                    "ELEMENT_ARRAY_BARRIER_BIT", "UNIFORM_BARRIER_BIT"))
FETCH, IMAGE, COMMAND = BITS["TEXTURE_FETCH_BARRIER_BIT"], BITS["SHADER_IMAGE_ACCESS_BARRIER_BIT"], BITS["COMMAND_BARRIER_BIT"]
BUFFER_UPDATE, TEXTURE_UPDATE = BITS["BUFFER_UPDATE_BARRIER_BIT"], BITS["TEXTURE_UPDATE_BARRIER_BIT"]
PIXEL, FRAMEBUFFER, FEEDBACK = BITS["PIXEL_BUFFER_BARRIER_BIT"], BITS["FRAMEBUFFER_BARRIER_BIT"], BITS["TRANSFORM_FEEDBACK_BARRIER_BIT"]
TEXTURE_CLASSES = (moderngl.Texture, moderngl.TextureArray, moderngl.Texture3D, moderngl.TextureCube)
_SKIP_FILES = (str(Path(moderngl.__file__).parent), str(Path(_moderngl.__file__).with_suffix("")), __file__)
_ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Access:
    key: tuple  # ("buffer" | "texture", GL name)
    bit: int  # the barrier bit of the path
    read: bool
    write: bool
    via: str  # "storage block Particles (binding 3)"
    incoherent: bool = False  # a shader's store: makes every bit pending


@dataclass(frozen=True)
class Writer:
    where: str
    program: str
    via: str
    frame: int


@dataclass(frozen=True)
class Hazard:
    frame: int
    where: str
    program: str
    key: tuple
    access: Access
    writer: Writer

    @property
    def missing(self) -> str:
        return BIT_NAMES[self.access.bit]


class HazardRecorder:
    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.gl = GlState(ctx)
        self.pending: dict[tuple, dict[int, Writer]] = {}
        self.hazards: list[Hazard] = []
        self.mismatches: list[str] = []  # image units and samplers bound to what they may not read (GL 4.5)
        self.frame = 0
        self.commands = 0  # dispatches and draws seen (a test that records nothing is caught)
        self.log: list[tuple] = []  # (frame, where, command, accesses) of every recorded command, and barriers
        self._labels: list[str] = []
        self._names: dict[tuple, str] = {}  # frame-resource names given by name_resources
        self._made: dict[tuple, str] = {}  # where the object was made
        self._sources: dict[int, list[str]] = {}  # program GL name -> stage sources
        self._parsed: dict[int, tuple] = {}  # program GL name -> _declarations of its sources
        self._program_names: dict[int, str] = {}
        self._stack = None
        # Which glMemoryBarrier call sites order something: a site is used when it
        # cleared a pending bit that a later access went through, or when it stands between an
        # access of a resource and a later incoherent write of it (write after read: an
        # execution dependency, which only a barrier gives between two dispatches).
        self.barrier_sites: dict[str, int] = {}  # file:line -> calls
        self.used_sites: set[str] = set()
        self._cleared: dict[tuple, set[str]] = {}  # (resource, bit) -> sites that cleared it since its write
        self._since_access: dict[tuple, set[str]] = {}  # resource -> sites called since its last access

    # -- installing -----------------------------------------------------------------------
    def __enter__(self):
        self._stack = ExitStack()
        try:
            for owner, attr, make in self._wrappers():
                self._stack.enter_context(patched(owner, attr, make(getattr(owner, attr))))
        except BaseException:
            self._stack.close()
            raise
        return self

    def __exit__(self, *exc):
        self._stack.close()
        return False

    def _wrappers(self):
        yield moderngl.ComputeShader, "run", self._wrap_dispatch
        yield moderngl.ComputeShader, "run_indirect", self._wrap_dispatch
        for attr in ("render", "render_indirect", "transform"):
            yield moderngl.VertexArray, attr, self._wrap_draw
        yield moderngl.Context, "memory_barrier", self._wrap_barrier
        for attr in ("read", "read_into", "read_chunks", "read_chunks_into"):
            yield moderngl.Buffer, attr, lambda f: self._wrap_transfer(f, lambda b, args: [_buffer_access(b, read=True)])
        for attr in ("write", "write_chunks", "clear"):
            yield moderngl.Buffer, attr, lambda f: self._wrap_transfer(f, lambda b, args: [_buffer_access(b, write=True)])
        yield moderngl.Buffer, "orphan", self._wrap_orphan
        yield moderngl.Context, "copy_buffer", lambda f: self._wrap_transfer(f, _copy_buffer_accesses)
        for cls in TEXTURE_CLASSES:
            yield cls, "read", lambda f: self._wrap_transfer(f, lambda t, args: [_texture_access(t, read=True)])
            yield cls, "read_into", lambda f: self._wrap_transfer(f, _texture_read_into_accesses)
            yield cls, "write", lambda f: self._wrap_transfer(f, _texture_write_accesses)
            yield cls, "build_mipmaps", lambda f: self._wrap_transfer(
                f, lambda t, args: [_texture_access(t, read=True, write=True)])
        yield moderngl.Framebuffer, "clear", lambda f: self._wrap_transfer(f, self._fbo_clear_accesses)
        yield moderngl.Framebuffer, "read", lambda f: self._wrap_transfer(f, self._fbo_read_accesses)
        yield moderngl.Framebuffer, "read_into", lambda f: self._wrap_transfer(f, self._fbo_read_accesses)
        yield moderngl.Context, "clear", lambda f: self._wrap_transfer(f, self._ctx_clear_accesses)
        yield moderngl.Context, "copy_framebuffer", lambda f: self._wrap_transfer(f, self._copy_framebuffer_accesses)
        for attr in ("buffer", "texture", "texture_array", "texture3d", "texture_cube", "depth_texture",
                     "depth_texture_cube"):
            yield moderngl.Context, attr, self._wrap_create
        yield moderngl.Context, "program", self._wrap_program
        yield moderngl.Context, "compute_shader", self._wrap_program
        yield programs_module.ProgramHandle, "build", self._wrap_build
        yield GpuTimers, "scope", self._wrap_scope

    # -- labels -----------------------------------------------------------------------------
    @contextmanager
    def label(self, name: str):
        """Name what runs inside the block (a pass, a step, a debug view)."""
        self._labels.append(name)
        try:
            yield
        finally:
            self._labels.pop()

    def watch(self, renderer) -> None:
        """Label each pass of ``renderer`` (and its simulate step) by name while it runs; the
        passes' own timer scopes (steps) nest inside."""
        for p in renderer.passes:
            p.execute = self._labelled(p.name, p.execute)
        sim = renderer.simulation
        sim.run = self._labelled("simulate", sim.run)

    def _labelled(self, name, fn):
        def run(*args, **kwargs):
            with self.label(name):
                return fn(*args, **kwargs)

        return run

    def next_frame(self) -> None:
        self.frame += 1

    def name_resources(self, resources: dict) -> None:
        """Name resources after the frame's (``frame.resources``: name -> moderngl object)."""
        for name, obj in resources.items():
            key = _key(obj)
            if key is not None:
                self._names.setdefault(key, name)

    def describe(self, key: tuple) -> str:
        kind, glo = key
        text = f"{kind} {glo}"
        if key in self._names:
            text += f" '{self._names[key]}'"
        if key in self._made:
            text += f" (made at {self._made[key]})"
        return text

    def _where(self) -> str:
        return " / ".join(self._labels) or "outside any labelled pass"

    def report(self) -> str:
        lines, seen = [], set()
        for h in self.hazards:
            a, w = h.access, h.writer
            line = (f"{h.where} [{h.program}] {'writes' if a.write and not a.read else 'reads'} "
                    f"{self.describe(h.key)} through {a.via} without {h.missing} after "
                    f"{w.where} [{w.program}] wrote it through {w.via}"
                    + (" in the previous frame" if w.frame < h.frame else ""))
            if line not in seen:
                seen.add(line)
                lines.append(line)
        return (f"{len(lines)} memory hazard(s):\n" + "\n".join(lines)
                + "".join(f"\nformat mismatch: {m}" for m in self.mismatches))

    # -- the model --------------------------------------------------------------------------
    def _record(self, accesses, program: str, run):
        """Check ``accesses`` against the pending bits, run the command, then make the
        incoherent writes' bits pending."""
        where = self._where()
        self.log.append((self.frame, where, program, tuple(accesses)))
        for a in accesses:
            writer = self.pending.get(a.key, {}).get(a.bit)
            if writer is not None:
                self.hazards.append(Hazard(self.frame, where, program, a.key, a, writer))
            self.used_sites |= self._cleared.get((a.key, a.bit), set())
            if a.incoherent and a.write:
                self.used_sites |= self._since_access.get(a.key, set())
        result = run()
        for a in accesses:
            self._since_access[a.key] = set()
            if a.incoherent and a.write:
                w = Writer(where, program, a.via, self.frame)
                self.pending[a.key] = {bit: w for bit in BITS.values()}
                for bit in BITS.values():
                    self._cleared.pop((a.key, bit), None)
        return result

    def _wrap_barrier(self, fn):
        def memory_barrier(ctx, barriers=moderngl.ALL_BARRIER_BITS, by_region=False):
            self.log.append((self.frame, self._where(), "memory_barrier", barriers))
            site = _caller()
            self.barrier_sites[site] = self.barrier_sites.get(site, 0) + 1
            for key in list(self.pending):
                for b in self.pending[key]:
                    if b & barriers:
                        self._cleared.setdefault((key, b), set()).add(site)
                left = {b: w for b, w in self.pending[key].items() if not b & barriers}
                if left:
                    self.pending[key] = left
                else:
                    del self.pending[key]
            for sites in self._since_access.values():
                sites.add(site)
            return fn(ctx, barriers, by_region)

        return memory_barrier

    def _wrap_transfer(self, fn, accesses_of):
        """``accesses_of(obj, arguments)``: the accesses of a call, from its arguments by name."""
        signature = inspect.signature(fn)

        def transfer(obj, *args, **kwargs):
            bound = signature.bind(obj, *args, **kwargs)
            bound.apply_defaults()
            accesses = accesses_of(obj, bound.arguments)
            return self._record(accesses, type(obj).__name__ + "." + fn.__name__, lambda: fn(obj, *args, **kwargs))

        transfer.__name__ = fn.__name__
        return transfer

    def _wrap_orphan(self, fn):
        def orphan(buf, *args, **kwargs):
            self.pending.pop(_key(buf), None)  # new storage: nothing written to it yet
            return fn(buf, *args, **kwargs)

        return orphan

    # -- dispatches and draws ------------------------------------------------------------------
    def _wrap_dispatch(self, fn):
        def dispatch(shader, *args, **kwargs):
            self.commands += 1
            accesses = self.program_accesses(shader)
            if fn.__name__ == "run_indirect":
                accesses.append(_buffer_access(args[0] if args else kwargs["buffer"], read=True, bit=COMMAND,
                                               via="the indirect dispatch buffer"))
            return self._record(accesses, self.program_name(shader), lambda: fn(shader, *args, **kwargs))

        dispatch.__name__ = fn.__name__
        return dispatch

    def _wrap_draw(self, fn):
        def draw(vao, *args, **kwargs):
            self.commands += 1
            accesses = self.program_accesses(vao.program)
            attribs, elements = self.gl.vertex_buffers(vao.glo)
            accesses += [Access(("buffer", b), ATTRIB, True, False, "a vertex attribute") for b in sorted(attribs)]
            if vao.index_buffer is not None and elements:
                accesses.append(Access(("buffer", elements), ELEMENT, True, False, "the element (index) buffer"))
            if fn.__name__ == "transform":
                outs = args[0] if args else kwargs["buffer"]
                for out in outs if isinstance(outs, (list, tuple)) else [outs]:
                    accesses.append(_buffer_access(out, write=True, bit=FEEDBACK, via="transform feedback"))
            else:
                accesses += self._attachment_accesses(self.gl.draw_framebuffer(), read=True, write=True)
            if fn.__name__ == "render_indirect":
                accesses.append(_buffer_access(args[0] if args else kwargs["buffer"], read=True, bit=COMMAND,
                                               via="the indirect draw buffer"))
            return self._record(accesses, self.program_name(vao.program), lambda: fn(vao, *args, **kwargs))

        draw.__name__ = fn.__name__
        return draw

    def _attachment_accesses(self, fbo: int, read: bool, write: bool, only=None) -> list:
        out = []
        for index, textures in sorted(self.gl.attachments(fbo).items()):
            if only is not None and index != only:
                continue
            what = "the depth attachment" if index < 0 else f"colour attachment {index}"
            out += [Access(("texture", t), FRAMEBUFFER, read, write, f"{what} of framebuffer {fbo}")
                    for t in sorted(textures)]
        return out

    def program_accesses(self, program) -> list:
        """What ``program`` reads and writes now: its active members' bindings, asked of GL."""
        blocks, images = self._declared(program.glo)
        out = []
        for name, m in program._members.items():
            base = name.split("[", 1)[0]
            if isinstance(m, _moderngl.StorageBlock):
                acc = blocks.get(base, BOTH)
                buf = self.gl.storage_buffer(m.binding)
                if buf:
                    out.append(Access(("buffer", buf), SSBO, READ in acc, WRITE in acc,
                                      f"storage block {base} (binding {m.binding})", incoherent=True))
            elif isinstance(m, _moderngl.UniformBlock):
                buf = self.gl.uniform_buffer(m.binding)
                if buf:
                    out.append(Access(("buffer", buf), UNIFORM, True, False, f"uniform block {base} (binding {m.binding})"))
            elif isinstance(m, _moderngl.Uniform):
                out += self._uniform_accesses(program.glo, m, base, images)
        return out

    def _uniform_accesses(self, glo: int, m, base: str, images: dict) -> list:
        if m.gl_type == 0x92DB:  # GL_UNSIGNED_INT_ATOMIC_COUNTER
            raise NotImplementedError(f"atomic counter {base}: atomic counter buffers are not tracked by this checker")
        if m.gl_type not in SAMPLER_TARGETS and m.gl_type not in IMAGE_TYPES:
            return []
        out = []
        for unit in self.gl.units(glo, m.location, m.array_length):
            if m.gl_type in SAMPLER_TARGETS:
                target = SAMPLER_TARGETS[m.gl_type]
                if target == BINDING_BUFFER:
                    raise NotImplementedError(f"sampler {base}: buffer textures are not tracked by this checker")
                tex = self.gl.texture(unit, target)
                if tex:
                    self._check_sampler(glo, base, m.gl_type, unit, tex)
                    out.append(Access(("texture", tex), FETCH, True, False, f"sampler {base} (texture unit {unit})"))
                continue
            tex, can_read, can_write = self.gl.image(unit)
            acc = images.get(base, BOTH)
            if tex:
                self._check_image_format(glo, base, unit)
                out.append(Access(("texture", tex), IMAGE, READ in acc and can_read, WRITE in acc and can_write,
                                  f"image {base} (image unit {unit})", incoherent=True))
        return out

    def _mismatch(self, glo: int, what: str) -> None:
        line = f"{self._where()} [{self._program_names.get(glo, f'program {glo}')}]: {what}"
        if line not in self.mismatches:
            self.mismatches.append(line)

    def _check_sampler(self, glo: int, base: str, sampler_type: int, unit: int, tex: int) -> None:
        why = sampler_mismatch(sampler_type, *self.gl.sampling(unit, tex))
        if why:
            self._mismatch(glo, f"sampler {base} (texture unit {unit}, {self.describe(('texture', tex))}): {why}")

    def _check_image_format(self, glo: int, base: str, unit: int) -> None:
        declared = self._declarations(glo)[2].get(base, set())
        wanted = {IMAGE_FORMATS[f] for f in declared if f}
        bound = self.gl.image_format(unit)
        if wanted and bound not in wanted:
            names = {v: k for k, v in IMAGE_FORMATS.items()}
            self._mismatch(glo, f"image {base} is declared {' or '.join(sorted(f for f in declared if f))} "
                                f"but image unit {unit} is bound as {names.get(bound, hex(bound))}")

    def _declared(self, glo: int):
        blocks, images, _ = self._declarations(glo)
        return blocks, images

    def _declarations(self, glo: int) -> tuple[dict, dict, dict]:
        """(block accesses, image accesses, image formats) over the program's stage sources,
        parsed once per program (its sources are fixed when it is made)."""
        found = self._parsed.get(glo)
        if found is not None:
            return found
        blocks, images, formats = {}, {}, {}
        for src in self._sources.get(glo, ()):  # none: made before the recorder, all read and write
            b, i = declared_access(src)
            for mine, theirs in ((blocks, b), (images, i)):
                for name, acc in theirs.items():
                    mine[name] = mine.get(name, frozenset()) | acc
            for name, fmts in declared_image_formats(src).items():
                formats.setdefault(name, set()).update(fmts)
        found = self._parsed[glo] = (blocks, images, formats)
        return found

    def program_name(self, program) -> str:
        return self._program_names.get(program.glo, f"program {program.glo}")

    # -- framebuffer transfers ---------------------------------------------------------------
    def _fbo_clear_accesses(self, fbo, args):
        return self._attachment_accesses(fbo.glo, read=False, write=True)

    def _ctx_clear_accesses(self, ctx, args):
        return self._attachment_accesses(self.gl.draw_framebuffer(), read=False, write=True)

    def _fbo_read_accesses(self, fbo, args):
        out = self._attachment_accesses(fbo.glo, read=True, write=False, only=args["attachment"])
        if isinstance(args.get("buffer"), moderngl.Buffer):
            out.append(_buffer_access(args["buffer"], write=True, bit=PIXEL, via="a pixel pack buffer"))
        return out

    def _copy_framebuffer_accesses(self, ctx, args):
        dst, src = args["dst"], args["src"]
        out = self._attachment_accesses(src.glo, read=True, write=False)
        if isinstance(dst, moderngl.Framebuffer):
            return out + self._attachment_accesses(dst.glo, read=False, write=True)
        return out + [_texture_access(dst, write=True)]

    # -- objects and programs ----------------------------------------------------------------
    def _wrap_create(self, fn):
        def create(ctx, *args, **kwargs):
            obj = fn(ctx, *args, **kwargs)
            key = _key(obj)
            self.pending.pop(key, None)  # a GL name the driver handed out again
            self._names.pop(key, None)
            self._made[key] = _caller()
            return obj

        create.__name__ = fn.__name__
        return create

    def _wrap_program(self, fn):
        def make(ctx, *args, **kwargs):
            prog = fn(ctx, *args, **kwargs)
            self._sources[prog.glo] = [s for s in (*args, *kwargs.values()) if isinstance(s, str)]
            self._parsed.pop(prog.glo, None)  # a GL name the driver handed out again
            return prog

        make.__name__ = fn.__name__
        return make

    def _wrap_build(self, fn):
        def build(handle):
            prog = fn(handle)
            spec = handle.spec
            files = [spec[k] for k in ("compute", "vertex", "geometry", "fragment") if spec.get(k)]
            self._program_names[prog.glo] = " + ".join(files)
            return prog

        return build

    def _wrap_scope(self, fn):
        recorder = self

        @contextmanager
        def scope(timers, name):
            with recorder.label(name), fn(timers, name):
                yield

        return scope


def _key(obj):
    if isinstance(obj, moderngl.Buffer):
        return ("buffer", obj.glo)
    if isinstance(obj, TEXTURE_CLASSES):
        return ("texture", obj.glo)
    return None


def _buffer_access(buf, read=False, write=False, bit=BUFFER_UPDATE, via="Buffer.read/write/copy"):
    return Access(("buffer", buf.glo), bit, read, write, via)


def _texture_access(tex, read=False, write=False):
    return Access(("texture", tex.glo), TEXTURE_UPDATE, read, write, "Texture.read/write")


def _copy_buffer_accesses(ctx, args):
    dst, src = args["dst"], args["src"]
    return [_buffer_access(src, read=True, via="Context.copy_buffer (source)"),
            _buffer_access(dst, write=True, via="Context.copy_buffer (destination)")]


def _texture_read_into_accesses(tex, args):
    out = [_texture_access(tex, read=True)]
    if isinstance(args["buffer"], moderngl.Buffer):
        out.append(_buffer_access(args["buffer"], write=True, bit=PIXEL, via="a pixel pack buffer"))
    return out


def _texture_write_accesses(tex, args):
    out = [_texture_access(tex, write=True)]
    if isinstance(args["data"], moderngl.Buffer):
        out.append(_buffer_access(args["data"], read=True, bit=PIXEL, via="a pixel unpack buffer"))
    return out


def _caller() -> str:
    """file:line of the first caller outside moderngl and this module."""
    f = sys._getframe(2)
    while f is not None and f.f_code.co_filename.startswith(_SKIP_FILES):
        f = f.f_back
    if f is None:
        return "?"
    path = Path(f.f_code.co_filename)
    try:
        path = path.resolve().relative_to(_ROOT)
    except ValueError:
        pass
    return f"{path}:{f.f_lineno}"
