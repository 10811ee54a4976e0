"""Checks compiled into psmlab's shaders for a test: a rewrite of each program's final source
(app/gpu/programs.py) turns some operations into checked ones that set a bit per call site in a
storage buffer when they go wrong; the test reads back which sites did, as shaders/FILE:LINE.
Used by test_texel_fetch_bounds.py and test_shared_bounds.py."""
from __future__ import annotations

from contextlib import contextmanager

import moderngl
import numpy as np

from app.gpu import programs
from frame_bytes import frame_bytes, random_frames

CHECK_BINDING = 79  # of the 80 storage-buffer bindings llvmpipe has; psmlab's stay below 16
MAX_SITES = 4096
MARK = f"""layout(std430, binding = {CHECK_BINDING}) buffer PsmlabSiteCheck {{ uint psmlab_sites[]; }};
void psmlab_mark(int site, bool wrong) {{
    if (wrong) atomicOr(psmlab_sites[site / 32], 1u << uint(site % 32));
}}
"""


class SiteCheck:
    """``rewrite(line, site, text)`` returns a line of the final source ``text`` with its checked
    operations, calling ``site()`` for the number of each (the line's origin); ``helpers`` is the
    GLSL the rewritten lines call, put after the #version line (and any #extension lines) with
    MARK; ``applies(text)`` says whether a program is rewritten at all."""

    def __init__(self, ctx, rewrite, helpers: str, applies):
        self.ctx, self.rewrite, self.helpers, self.applies = ctx, rewrite, helpers, applies
        self.origins: list[str] = []
        self.flags = ctx.buffer(reserve=MAX_SITES // 8)
        self.flags.write(bytes(MAX_SITES // 8))

    def expand(self, src: programs.Source) -> programs.Source:
        if not self.applies(src.text):
            return src
        lines = src.text.split("\n")
        head = 1 + max((n for n, line in enumerate(lines) if line.lstrip().startswith("#extension")), default=0)
        out = lines[:head]
        for n in range(head, len(lines)):
            def site(n=n):
                self.origins.append(src.locate(n + 1))
                assert len(self.origins) < MAX_SITES
                return len(self.origins) - 1
            out.append(self.rewrite(lines[n], site, src.text))
        added = MARK + self.helpers
        text = "\n".join(out[:head]) + "\n" + added + "\n".join(out[head:])
        origin = src.origin[:head] + [("<check>", 0)] * added.count("\n") + src.origin[head:]
        return programs.Source(text, origin, src.files)

    def bind(self) -> None:
        self.flags.bind_to_storage_buffer(CHECK_BINDING)

    def wrong(self) -> list[str]:
        """The sites that went wrong since the last call (and clears them)."""
        self.ctx.memory_barrier(moderngl.BUFFER_UPDATE_BARRIER_BIT)
        bits = np.unpackbits(np.frombuffer(self.flags.read(), np.uint8), bitorder="little")
        self.flags.write(bytes(MAX_SITES // 8))
        return sorted({self.origins[i] for i in np.nonzero(bits)[0]})

    @property
    def sites(self) -> int:
        return len(self.origins)


def patch_expand(monkeypatch, transform) -> None:
    """Programs built from here on (by any ShaderLibrary) compile ``transform(source)`` of each
    final source (a programs.Source) instead of the source itself."""
    expand = programs.ShaderLibrary.expand
    monkeypatch.setattr(programs.ShaderLibrary, "expand",
                        lambda library, rel, defines=None, includes=None: transform(expand(library, rel, defines, includes)))


@contextmanager
def installed(ctx, monkeypatch, rewrite, helpers: str, applies):
    """A SiteCheck (its arguments) that programs built inside the block, by any ShaderLibrary,
    carry; its buffer bound, and released after."""
    check = SiteCheck(ctx, rewrite, helpers, applies)
    patch_expand(monkeypatch, check.expand)
    check.bind()
    try:
        yield check
    finally:
        check.flags.release()


def run_checked(ctx, check: SiteCheck, root, name: str, source: str, groups: tuple, setup=None) -> list[str]:
    """Compile ``source`` as shaders/``name`` (under ``root``) with ``check`` in it, run ``groups``
    work groups after ``setup(program)``, and return the sites that went wrong."""
    (root / name).write_text(source)
    library = programs.ShaderLibrary(ctx, root=root)
    try:
        program = library.compute(name).program
        if setup is not None:
            setup(program)
        check.bind()
        program.run(*groups)
        return check.wrong()
    finally:
        library.release()


def wrong_in_variant(ctx, scene, check: SiteCheck, variant: str) -> list[str]:
    """The sites that went wrong in two frames (and every debug view) of a frame variant of
    test_frame_hazards.py; asserts the variant built checked programs."""
    before = check.sites
    frame_bytes(ctx, scene, variant)
    assert check.sites > before
    return check.wrong()


def wrong_in_random_walk(ctx, scene, check: SiteCheck, seed: int) -> list[tuple[int, list[str]]]:
    """(frame, the sites that went wrong in it) for each frame of frame_bytes.random_frames
    where any did."""
    found = [(n, check.wrong()) for n, _ in enumerate(random_frames(ctx, scene, seed))]
    return [(n, wrong) for n, wrong in found if wrong]
