"""Whether a sampler uniform may read the texture bound to its unit, by the GL 4.5 rules that
llvmpipe forgives and NVIDIA does not (the hazard checker, tests/gl_hazards.py, asks at each draw
and dispatch):

- a float, int or uint sampler reads a texture of a float or normalized, a signed integer or an
  unsigned integer internal format; any other pairing is undefined (GL 4.5, 11.1.3.5);
- a shadow sampler reads a depth texture with TEXTURE_COMPARE_MODE = COMPARE_REF_TO_TEXTURE, and
  any other sampler of a depth texture needs the compare mode NONE (8.23, 11.1.3.5);
- an integer texture is complete only with NEAREST magnification and NEAREST or
  NEAREST_MIPMAP_NEAREST minification (8.17); an incomplete one reads as (0, 0, 0, 1).

The filters and compare mode are the bound sampler object's where one is bound, else the
texture's."""
from __future__ import annotations

SHADOW = {0x8B61, 0x8B62, 0x8B64, 0x8DC3, 0x8DC4, 0x8DC5, 0x900D}
SIGNED = {*range(0x8DC9, 0x8DD1), 0x9109, 0x910C, 0x900E}
UNSIGNED = {*range(0x8DD1, 0x8DD9), 0x910A, 0x910D, 0x900F}
# sized internal formats by class (GL 4.5 tables 8.12, 8.13)
SIGNED_FORMATS = {0x8D82, 0x8D83, 0x8D88, 0x8D89, 0x8D8E, 0x8D8F, 0x823B, 0x8239, 0x8237, 0x8235, 0x8233, 0x8231}
UNSIGNED_FORMATS = {0x8D70, 0x8D71, 0x8D76, 0x8D77, 0x906F, 0x8D7C, 0x8D7D, 0x823C, 0x823A, 0x8238, 0x8236, 0x8234,
                    0x8232}
DEPTH_FORMATS = {0x1902, 0x81A5, 0x81A6, 0x81A7, 0x8CAC, 0x88F0, 0x8CAD}
NEAREST, NEAREST_MIPMAP_NEAREST = 0x2600, 0x2700
COMPARE_NONE, COMPARE_REF_TO_TEXTURE = 0, 0x884E


def sampler_mismatch(sampler_type: int, internal_format: int, min_filter: int, mag_filter: int,
                     compare_mode: int) -> str | None:
    """Why this sampler may not read this texture, or None."""
    integer = internal_format in SIGNED_FORMATS | UNSIGNED_FORMATS
    kind = "uint" if sampler_type in UNSIGNED else "int" if sampler_type in SIGNED else "float"
    texture_kind = "uint" if internal_format in UNSIGNED_FORMATS else "int" if internal_format in SIGNED_FORMATS else "float"
    if kind != texture_kind:
        return f"a {kind} sampler reads a texture of {texture_kind} internal format 0x{internal_format:04X}"
    if sampler_type in SHADOW:
        if internal_format not in DEPTH_FORMATS:
            return f"a shadow sampler reads a texture of internal format 0x{internal_format:04X}, not a depth format"
        if compare_mode != COMPARE_REF_TO_TEXTURE:
            return "a shadow sampler reads a depth texture with TEXTURE_COMPARE_MODE = NONE"
    elif internal_format in DEPTH_FORMATS and compare_mode != COMPARE_NONE:
        return "a non-shadow sampler reads a depth texture with TEXTURE_COMPARE_MODE = COMPARE_REF_TO_TEXTURE"
    if integer and (mag_filter != NEAREST or min_filter not in (NEAREST, NEAREST_MIPMAP_NEAREST)):
        return (f"an integer texture (internal format 0x{internal_format:04X}) with a filter other than NEAREST "
                f"(min 0x{min_filter:04X}, mag 0x{mag_filter:04X}) is incomplete")
    return None
