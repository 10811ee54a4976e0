"""How a program's final GLSL source declares its storage blocks and images: read, write or both,
and in which image format.

The hazard checker (tests/gl_hazards.py) gets *which* blocks and images a program uses from the
program itself (moderngl's members: only the active ones survive linking), and *how* from the
declaration's memory qualifiers here: ``readonly`` -> read, ``writeonly`` -> write, neither
-> read and write. The source is the text the driver compiled (app/gpu/programs.py: includes
expanded, defines injected), preprocessed as the compiler does (glsl_flow.preprocess: the
``#if`` branches of this variant kept, object-like ``#define``s substituted, so
``SSAO_LAYER_ACCESS`` is ``readonly`` or ``writeonly`` by program and ``PSM_IMAGE_FORMAT``
rgba8 or rgba16f). Qualifiers on single members of a block are not read: such a block counts
as read and write (conservative).
"""
from __future__ import annotations

import re

from glsl_flow import preprocess

READ, WRITE = "read", "write"
BOTH = frozenset((READ, WRITE))
_LAYOUT = re.compile(r"\blayout\s*\([^)]*\)")
_WORD = re.compile(r"\b\w+\b")
_IMAGE_TYPE = re.compile(r"^[iu]?image(1D|2D|3D|Cube|2DRect|Buffer|1DArray|2DArray|CubeArray|2DMS|2DMSArray)$")


def _access(words: set) -> frozenset:
    if "readonly" in words and "writeonly" in words:
        return frozenset()  # neither read nor written (GLSL allows it: imageSize only)
    if "readonly" in words:
        return frozenset((READ,))
    if "writeonly" in words:
        return frozenset((WRITE,))
    return BOTH


# GLSL's image format qualifiers (GLSL 4.50, 4.4.7) and the GL internal format each names: an
# image unit bound with another format makes the shader's loads, stores and atomics undefined
# (GL 4.5, 8.26), which llvmpipe converts and NVIDIA reinterprets.
IMAGE_FORMATS = {
    "rgba32f": 0x8814, "rgba16f": 0x881A, "rg32f": 0x8230, "rg16f": 0x822F, "r11f_g11f_b10f": 0x8C3A,
    "r32f": 0x822E, "r16f": 0x822D, "rgba16": 0x805B, "rgb10_a2": 0x8059, "rgba8": 0x8058, "rg16": 0x822C,
    "rg8": 0x822B, "r16": 0x822A, "r8": 0x8229, "rgba16_snorm": 0x8F9B, "rgba8_snorm": 0x8F97,
    "rg16_snorm": 0x8F99, "rg8_snorm": 0x8F95, "r16_snorm": 0x8F98, "r8_snorm": 0x8F94,
    "rgba32i": 0x8D82, "rgba16i": 0x8D88, "rgba8i": 0x8D8E, "rg32i": 0x823B, "rg16i": 0x8239, "rg8i": 0x8237,
    "r32i": 0x8235, "r16i": 0x8233, "r8i": 0x8231, "rgba32ui": 0x8D70, "rgba16ui": 0x8D76, "rgb10_a2ui": 0x906F,
    "rgba8ui": 0x8D7C, "rg32ui": 0x823C, "rg16ui": 0x823A, "rg8ui": 0x8238, "r32ui": 0x8236, "r16ui": 0x8234,
    "r8ui": 0x8232,
}


def declared_image_formats(source: str) -> dict:
    """{image uniform name: the format qualifier of its declaration, or None without one (a
    writeonly image may leave it out)} for every image uniform declared in ``source``; a name
    declared twice gets the set of its formats."""
    formats: dict = {}
    for head in re.split(r"[;{}]", preprocess(source)):
        words = _WORD.findall(_LAYOUT.sub(" ", head))
        if "uniform" not in words:
            continue
        for i, w in enumerate(words[:-1]):
            if _IMAGE_TYPE.match(w):
                qualifiers = {q for layout in _LAYOUT.findall(head) for q in _WORD.findall(layout)}
                named = sorted(qualifiers & IMAGE_FORMATS.keys()) or [None]
                formats.setdefault(words[i + 1], set()).update(named)
    return formats


def declared_access(source: str) -> tuple[dict, dict]:
    """({storage block name: access}, {image uniform name: access}), access a frozenset of
    READ/WRITE, for every declaration in ``source`` (a name declared twice: the union)."""
    blocks: dict = {}
    images: dict = {}
    # A declaration runs from the end of the previous statement or block to ';' or '{'.
    for head in re.split(r"[;{}]", preprocess(source)):
        head = _LAYOUT.sub(" ", head)
        words = _WORD.findall(head)
        if "buffer" in words:
            i = words.index("buffer")
            if i + 1 < len(words):
                name = words[i + 1]
                blocks[name] = blocks.get(name, frozenset()) | _access(set(words[:i]))
        elif "uniform" in words:
            for i, w in enumerate(words[:-1]):
                if _IMAGE_TYPE.match(w):
                    name = words[i + 1]
                    images[name] = images.get(name, frozenset()) | _access(set(words[:i]))
    return blocks, images
