"""The talk's figures, read from talk_figures.toml (shipped beside this module).

The GTX 680 times, hit rates and configurations of the GDC 2013 talk are written once, in that
file, each with the slide and line of the talk's text it comes from; the sweeps, the targets,
the tables and the plots all read them through ``talk_figures()``. A malformed file is a
``TalkFiguresError`` that names the file and the key.
"""
from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path

from app.errors import PsmlabError
from app.settings import read_toml

TALK_FILE = Path(__file__).with_name("talk_figures.toml")
PSM_STEP_KEYS = ("clear_ms", "voxelize_ms", "propagate_ms", "total_ms")
# How a figure cites the talk's text, which has no slide numbers: the slide's title, the line.
CITATION = re.compile(r"slide '[^']+' \(seed line \d+\)")
SSAO_KEYS = ("full_res_ms", "deinterleave_ms", "ao_ms", "interleave_ms", "interleaved_ms",
             "hit_rate_full_res", "hit_rate_4x4")


class TalkFiguresError(PsmlabError):
    """talk_figures.toml is missing a figure or holds one of the wrong kind."""


@dataclass(frozen=True)
class PsmSteps:
    """GPU ms of the talk's PSM generation (256³, 8K large particles)."""

    clear_ms: float
    voxelize_ms: float  # the talk's "Render to PSM"
    propagate_ms: float
    total_ms: float


@dataclass(frozen=True)
class SsaoFigures:
    """The talk's SSAO figures at one screen size."""

    size: tuple[int, int]
    full_res_ms: float  # full-res jittered
    deinterleave_ms: float  # the 4x4 path's STEP 1
    ao_ms: float  # STEP 2
    interleave_ms: float  # STEP 3
    interleaved_ms: float  # the 4x4 path's total
    hit_rate_full_res: float  # texture-cache hit rate, non-interleaved
    hit_rate_4x4: float


@dataclass(frozen=True)
class TalkFigures:
    gpu: str
    particles: int
    psm_resolution: int
    psm_depth: int
    coverage_tiles: int  # the coverage mask's tiles per side
    extreme_resolution: int  # the "extreme" PSM size
    extreme_depth: int
    psm: dict  # {coverage optimization on: PsmSteps}
    ssao: dict  # {(width, height): SsaoFigures}, in the file's order
    sources: dict  # {dotted key: the citation}


_KINDS = {int: "a whole number", float: "a number", str: "a string"}


class _Reader:
    """Takes figures out of the parsed file; every refusal names the file and the dotted key."""

    def __init__(self, path: Path, table: dict):
        self.path, self.table, self.sources = path, table, {}

    def fail(self, key: str, what: str):
        raise TalkFiguresError(f"{self.path}: {key}: {what}")

    def table_at(self, key: str) -> dict:
        node = self.table
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
            if not isinstance(node, dict):
                self.fail(key, "missing table")
        return node

    def figure(self, key: str, kind: type):
        parent, _, name = key.rpartition(".")
        entry = (self.table_at(parent) if parent else self.table).get(name)
        if not isinstance(entry, dict) or set(entry) != {"value", "source"}:
            self.fail(key, "expected { value = ..., source = \"slide '...' (seed line N)\" }")
        value, source = entry["value"], entry["source"]
        if not isinstance(source, str) or not CITATION.search(source):
            self.fail(key, f"the source must cite the talk's text as \"slide 'TITLE' (seed line N)\", got {source!r}")
        if isinstance(value, bool) or not isinstance(value, (int, float) if kind is float else kind):
            self.fail(key, f"expected {_KINDS[kind]}, got {value!r}")
        if kind is not str and value <= 0:
            self.fail(key, f"expected a positive number, got {value!r}")
        self.sources[key] = source
        return kind(value)


def _size_key(reader: _Reader, name: str) -> tuple[int, int]:
    width, sep, height = name.partition("x")
    if not (sep and width.isdigit() and height.isdigit()):
        reader.fail(f"ssao.{name}", "expected a table named WIDTHxHEIGHT, e.g. [ssao.1920x1200]")
    return int(width), int(height)


def load_talk_figures(path=TALK_FILE) -> TalkFigures:
    """Read and check a talk-figures file (the shipped one by default)."""
    path = Path(path)
    r = _Reader(path, read_toml(path, "talk-figures file"))
    psm = {coverage: PsmSteps(*(r.figure(f"psm.{table}.{k}", float) for k in PSM_STEP_KEYS))
           for coverage, table in ((False, "no_opt"), (True, "coverage_opt"))}
    sizes = [_size_key(r, name) for name in r.table_at("ssao")]
    if not sizes:
        r.fail("ssao", "expected at least one screen size")
    ssao = {size: SsaoFigures(size, *(r.figure(f"ssao.{size[0]}x{size[1]}.{k}", float) for k in SSAO_KEYS))
            for size in sizes}
    ints = {k: r.figure(f"psm.{k}", int)
            for k in ("particles", "resolution", "depth", "coverage_tiles", "extreme_resolution", "extreme_depth")}
    return TalkFigures(gpu=r.figure("gpu", str), particles=ints["particles"], psm_resolution=ints["resolution"],
                       psm_depth=ints["depth"], coverage_tiles=ints["coverage_tiles"],
                       extreme_resolution=ints["extreme_resolution"], extreme_depth=ints["extreme_depth"],
                       psm=psm, ssao=ssao, sources=dict(r.sources))


@functools.cache
def talk_figures() -> TalkFigures:
    """The shipped figures, read once per process."""
    return load_talk_figures(TALK_FILE)
