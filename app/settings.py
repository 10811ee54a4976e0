"""The one settings schema: every key, its type, range, default and meaning.

Scene files (their ``[settings]`` table), presets, ``--set KEY=VALUE`` and the UI all go
through this module, so a value is checked the same way wherever it comes from. A refused
value raises SettingsError naming the key, the value and what is allowed.

Layers, lowest first: schema defaults < scene file < preset < ``--set`` < UI edits, built by
``layered_settings`` (the only place that orders them).
A key whose default is ``None`` means "as the scene file says" (the scene's emitters
and light); setting it overrides the scene.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from app.errors import SettingsError
from app.fileio import atomic_write_text


@dataclass(frozen=True)
class Setting:
    key: str
    kind: str  # "int" | "float" | "bool" | "choice" | "size" | "vec3"
    default: Any
    doc: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple = ()
    nullable: bool = False  # None = "as the scene says"
    auto: bool = False  # "auto": resolved per GPU from its device profile (app/profile.py)

    @property
    def group(self) -> str:
        return self.key.split(".", 1)[0]

    def allowed(self) -> str:
        if self.kind == "choice":
            text = " | ".join(str(c) for c in self.choices if not (self.auto and c == "auto"))
        elif self.kind == "bool":
            text = "true | false"
        elif self.kind == "size":
            text = f"WxH with {int(self.lo)} <= W, H <= {int(self.hi)}"
        elif self.kind == "vec3":
            text = ("three finite numbers, not all zero: a squared length of at least 1e-12, i.e. a length of "
                    "at least 1e-6 (e.g. 0.3,-1,0.2)")
        else:
            text = f"{self.kind} in [{_fmt(self.lo)}, {_fmt(self.hi)}]"
        if self.nullable:
            text += " (or unset: as the scene says)"
        if self.auto:
            text = "auto | " + text
        return text

    def parse(self, value: Any, where: str = "") -> Any:
        """Turn a TOML value or a --set string into a checked value, or raise SettingsError."""
        if value is None and self.nullable:
            return None
        if self.auto and isinstance(value, str) and value.strip().lower() == "auto":
            return "auto"
        try:
            out = _PARSERS[self.kind](self, value)
        except (TypeError, ValueError, OverflowError):
            raise SettingsError(self._refusal(value, where)) from None
        return out

    def _refusal(self, value: Any, where: str) -> str:
        prefix = f"{where}: " if where else ""
        return f"{prefix}setting '{self.key}' = {value!r} is not allowed: expected {self.allowed()}"


def _fmt(x):
    return "-inf" if x is None else (str(int(x)) if float(x).is_integer() else repr(x))


def _parse_bool(s: Setting, v):
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.strip().lower() in ("true", "1", "on", "yes"):
        return True
    if isinstance(v, str) and v.strip().lower() in ("false", "0", "off", "no"):
        return False
    raise ValueError


def _number(v, integer: bool):
    if isinstance(v, bool):
        raise TypeError
    if isinstance(v, str):
        v = v.strip()
        v = int(v, 10) if integer else float(v)
    if integer:
        if isinstance(v, float):
            if not v.is_integer():
                raise ValueError
            v = int(v)
        if not isinstance(v, int):
            raise TypeError
        return v
    if not isinstance(v, (int, float)):
        raise TypeError
    v = float(v)
    if not math.isfinite(v):
        raise ValueError
    return v


def _in_range(s: Setting, v):
    if (s.lo is not None and v < s.lo) or (s.hi is not None and v > s.hi):
        raise ValueError
    return v


def _parse_int(s, v):
    return _in_range(s, _number(v, True))


def _parse_float(s, v):
    return _in_range(s, _number(v, False))


def _parse_choice(s, v):
    if isinstance(v, bool):
        raise TypeError
    for c in s.choices:
        if isinstance(c, int) and not isinstance(v, str) and v == c:
            return c
        if str(c) == str(v).strip():
            return c
    raise ValueError


def _parse_size(s, v):
    if isinstance(v, str):
        parts = v.lower().replace(" ", "").split("x")
    elif isinstance(v, (list, tuple)):
        parts = list(v)
    else:
        raise TypeError
    if len(parts) != 2:
        raise ValueError
    w, h = (_number(p, True) for p in parts)
    _in_range(s, w)
    _in_range(s, h)
    return (w, h)


def _parse_vec3(s, v):
    if isinstance(v, str):
        parts = v.replace(" ", "").strip("()[]").split(",")
    elif isinstance(v, (list, tuple)):
        parts = list(v)
    else:
        raise TypeError
    if len(parts) != 3:
        raise ValueError
    xyz = tuple(_number(p, False) for p in parts)
    # Too large a vector would overflow to an infinite length and normalize to zero.
    if not 1e-12 <= sum(c * c for c in xyz) < math.inf:
        raise ValueError
    return xyz


_PARSERS: dict[str, Callable] = {
    "int": _parse_int,
    "float": _parse_float,
    "bool": _parse_bool,
    "choice": _parse_choice,
    "size": _parse_size,
    "vec3": _parse_vec3,
}

MAX_PARTICLES = 16_000_000

SCHEMA: tuple[Setting, ...] = (
    # Render
    Setting("render.size", "size", (1280, 720), "Render resolution in pixels (WxH).", 1, 16384),
    Setting("render.frames", "int", 1, "Frames rendered by a headless capture before the image is read.", 1, 100_000),
    Setting("render.time", "float", 0.0, "Scene time in seconds (particle motion is a function of seed and time).", 0.0, 1e6),
    Setting("render.animate", "bool", True, "In the window, advance scene time in real time.", None, None),
    Setting("render.exposure", "float", 1.0, "Linear exposure applied before the sRGB output.", 0.01, 16.0),
    Setting("render.shadow_map_size", "choice", 2048, "Opaque shadow map resolution (square).", choices=(512, 1024, 2048, 4096)),
    Setting("render.gbuffer_path", "choice", "auto", "How the G-buffer of the opaque receivers is made: fragment (the mesh rasterized into its four targets, 36 bytes a pixel through the raster back end) or compute (a visibility buffer: the same draw writes the depth and each pixel's triangle index, then one invocation per pixel, work groups of render.screen_group_shape, intersects its ray with that triangle and stores the four targets; the same coverage and depth, values within rounding). auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=('fragment', 'compute'), auto=True),
    Setting("render.composite_path", "choice", "auto", "How the composite (the lighting of the opaque receivers) runs: fragment (a full-screen triangle) or compute (one invocation per pixel, work groups of render.screen_group_shape); one shader body, shaders/scene/composite.glsl, the same image. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=('fragment', 'compute'), auto=True),
    Setting("render.output_path", "choice", "auto", "How the output pass (exposure, tone map, sRGB) runs: fragment or compute, as render.composite_path; one shader body, shaders/scene/output.glsl, the same image. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=('fragment', 'compute'), auto=True),
    Setting("render.screen_group_shape", "choice", "auto", "Work-group shape (W x H invocations) of the compute paths of render.gbuffer_path, render.composite_path and render.output_path; the screen bench sweeps every shape. Fragment paths ignore it. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=('8x8', '16x8', '16x16'), auto=True),
    # Particles (None: as the scene's emitters say)
    Setting("particles.count", "int", None, "Total particle count, shared among the scene's emitters in their proportions.", 0, MAX_PARTICLES, nullable=True),
    Setting("particles.radius", "float", None, "Particle radius in world units, for every emitter.", 1e-4, 100.0, nullable=True),
    Setting("particles.alpha", "float", None, "Peak particle opacity, for every emitter (alpha*(1-(d/r)^2)^2).", 0.0, 1.0, nullable=True),
    Setting("particles.seed", "int", None, "Random seed; emitter i uses seed + i.", 0, 2**31 - 1, nullable=True),
    Setting("particles.lit", "bool", True, "Particles are lit by the sun through the particle shadow (self-shadowing).", None, None),
    Setting("particles.resolution", "choice", "auto", "Where particles are blended: full (into the HDR image, the reference) or off-screen at half / quarter resolution against the nearest opaque depth, composited by a depth-aware upsample (Cantlay, GPU Gems 3 ch. 23). auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("full", "half", "quarter"), auto=True),
    Setting("particles.edge_refine", "bool", True, "With particles.resolution half/quarter: the pixels next to an opaque depth edge get the particles re-drawn at full resolution (Cantlay's mixed-resolution edges) instead of the nearest-depth upsample.", None, None),
    Setting("particles.upsample_path", "choice", "auto", "How the off-screen particles' upsample (particles.resolution half or quarter: hdr = hdr * T + C, depth-aware) runs: fragment (a blended full-screen triangle) or compute (one invocation per full-res pixel, work groups of render.screen_group_shape, the blend done on the HDR image in place); one shader body, shaders/scene/particles_upsample.glsl. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=('fragment', 'compute'), auto=True),
    Setting("particles.blend", "choice", "auto", "How particles are blended: raster (the sorted draw through the blend unit, the reference) or tiled (a compute pass bins them into 16x16-pixel screen tiles and blends each tile in shared memory, written once, as AMD's GPUParticles sample does); with particles.resolution half/quarter it blends the off-screen target. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("raster", "tiled"), auto=True),
    Setting("particles.expand", "choice", "auto", "How the raster particle draw makes each particle's quad facing the viewer: geometry (one point per particle from the sorted element buffer, expanded by a geometry shader; the reference) or vertex (vertex pulling: 6 vertices per particle as two triangles, no geometry shader and no vertex attributes, each vertex reading its particle's sorted index and record from storage buffers; the same triangles, so the same image up to rounding). On vertex the per-particle shading (the opaque shadow, and the particle shadow with psm.fetch=particle) runs per vertex, 6 times per particle. The compute blend of particles.blend=tiled ignores it; its edge re-draw (particles.edge_refine) is a raster draw and follows it. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("geometry", "vertex"), auto=True),
    # Light
    Setting("light.direction", "vec3", None, "Direction the light travels (from the light into the scene), world space.", nullable=True),
    Setting("light.intensity", "float", 3.0, "Sun intensity.", 0.0, 100.0),
    Setting("light.ambient", "float", 0.35, "Sky (ambient) intensity, modulated by SSAO.", 0.0, 10.0),
    # PSM
    Setting("psm.mode", "choice", "psm", "Particle shadows: psm (the talk's 3D map), external (Crytek-style 2D translucency map), fom (Fourier opacity map), moments (moment-based transmittance map), off.", choices=("psm", "external", "fom", "moments", "off")),
    Setting("psm.resolution", "choice", 256, "PSM width = height in texels.", choices=(32, 64, 128, 256, 512, 1024)),
    Setting("psm.depth", "choice", 256, "PSM slices along the light.", choices=(4, 8, 16, 32, 64, 128, 256, 512)),
    Setting("psm.coverage", "bool", True, "Coverage optimization: a mask of psm.coverage_tiles^2 tiles (raster: drawn in a second viewport; compute: marked by the voxelization, with occupancy bits per slice); propagation skips the rays of empty tiles. binned: the binning marks the mask (debug view); its tiles skip empty space whatever this says.", None, None),
    Setting("psm.coverage_tiles", "choice", 32, "Coverage mask size, tiles per side (the talk: 8; 32 gave the fastest sparse-scene propagation on the H100, tied with 16 on the compute path: docs/benchmarks.md, run 3, coverage mask size table). At most psm.resolution.", choices=(8, 16, 32, 64)),
    Setting("psm.format", "choice", "rgba8", "rgba8: the talk's multiplicative 4x8-bit packing; optical_depth: -ln T in 16-bit float, additive.", choices=("rgba8", "optical_depth")),
    Setting("psm.fetch", "choice", "pixel", "Where particles fetch their self-shadow: per pixel (the reference); per vertex of the particle's quad tessellated into psm.fetch_grid^2 cells, interpolated across them (the talk: fetch in the domain shader of tessellated particles; particles.blend=tiled draws no quads and fetches per pixel then); or per particle (once, at the centre).", choices=("pixel", "vertex", "particle")),
    Setting("psm.fetch_grid", "choice", 4, "psm.fetch=vertex: cells per side of the tessellated quad, (N+1)^2 shadow fetches a particle.", choices=(2, 4)),
    Setting("psm.memory_budget_mb", "int", 1024, "Refuse PSM sizes whose GPU memory exceeds this budget.", 1, 65536),
    Setting("psm.voxelize", "choice", "auto", "STEP 2: compute (one workgroup per particle, integer atomics into an optical-depth accumulator; fast where raster units are few, e.g. the H100), raster (the talk's geometry shader + multiplicative blending) or binned (particles binned by 8x8-ray light-space tile and 64-slice chunk, then one workgroup per tile sums its particles in shared memory and writes the propagated PSM once: STEPS 2-3 fused, no accumulator, no clear; memory about the PSM's plus its bins). auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("compute", "raster", "binned"), auto=True),
    Setting("psm.clear", "choice", "auto", "STEP 1 of psm.voxelize=raster: compute (imageStore of every voxel) or raster (framebuffer clear of the layered array). The compute voxelization clears in its propagation. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("compute", "raster"), auto=True),
    Setting("psm.keep_local", "bool", False, "Keep a copy of the voxelized local transmittances before propagation (debug view; costs a copy and its memory).", None, None),
    # Fourier opacity mapping (psm.mode=fom, app/shadows/fom/)
    Setting("fom.coefficients", "int", 4, "psm.mode=fom: Fourier terms K of the optical-depth density along each light ray (2K + 1 float32 values a texel).", 1, 8),
    Setting("fom.window", "choice", "hanning", "psm.mode=fom: window factors on the series against ringing: none, hanning (Jansen & Bavoil 2010) or lanczos (sinc).", choices=("none", "hanning", "lanczos")),
    Setting("fom.resolution", "choice", 256, "psm.mode=fom: map width = height in texels.", choices=(32, 64, 128, 256, 512, 1024)),
    Setting("psm.map_accumulate", "choice", "auto", "psm.mode=fom or moments: how the 2D depth-function map is summed: raster (one light-facing quad per particle, additive float blending on the raster units) or binned (particles binned by 8x8-texel light-space tile, then one workgroup per tile sums its particles' values in 64-bit fixed point in registers and writes each texel once: no blending, no clear, bit-identical whatever order the GPU runs particles in; memory the map's plus its bins). auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("raster", "binned"), auto=True),
    # Moment-based transmittance (psm.mode=moments, app/shadows/moments/)
    Setting("moments.basis", "choice", "power", "psm.mode=moments: power moments of depth (Peters et al. 2016) or trigonometric moments of depth on the circle, outside MBOIT's wrapping zone (Muenstermann et al. 2018).", choices=("power", "trigonometric")),
    Setting("moments.count", "choice", 4, "psm.mode=moments: moments a texel stores besides the optical depth: 4 or 8 (power: b_1..b_count; trigonometric: count / 2 complex moments). 8 resolve 4 layers on a ray exactly where 4 resolve 2.", choices=(4, 8)),
    Setting("moments.precision", "choice", "float32", "psm.mode=moments: storage of the optical depth and its moments (float16 halves the memory and needs a larger moments.bias; with 4 power moments use moments.quantize).", choices=("float32", "float16")),
    Setting("moments.quantize", "bool", False, "psm.mode=moments with 4 power moments (no effect on the other variants): store them through Peters & Klein's optimal quantization transform for 16-bit storage (Moment Shadow Mapping 2015, eq. 5), inverted on read. Measured: exact in float32, but in float16 additive storage further from float32 than plain moments (the transform is made for fixed-point storage; tests/shadows/moments/test_moments_variants.py).", None, None),
    Setting("moments.bias", "float", 5e-7, "psm.mode=moments: how far the normalized moments are pulled towards a fixed distribution's (app/shadows/moments/reconstruction.py) before the bound (keeps it defined; more bias, more leaking): measured on this project's scenes: float32 5e-7 (4 power moments), 5e-5 (8 power and the trigonometric moments: less leaves their Hankel or Toeplitz matrix too close to singular for float32 where a ray holds only a few layers); float16 5e-5 (4 or 8 power, 2 trigonometric), 5e-4 (4 trigonometric) (psmlab accuracy --suite techniques).", 1e-8, 0.1),
    Setting("moments.overestimation", "float", 0.25, "psm.mode=moments: 0 takes the Hamburger lower bound of the optical depth in front (leaks light), 1 the upper bound (too dark); MBOIT uses 0.25.", 0.0, 1.0),
    Setting("moments.resolution", "choice", 256, "psm.mode=moments: map width = height in texels.", choices=(32, 64, 128, 256, 512, 1024)),
    # SSAO
    Setting("ssao.enabled", "bool", True, "Screen-space ambient occlusion on the opaque receivers.", None, None),
    Setting("ssao.interleave", "choice", 4, "1: full-res jittered (the talk's 'before'); 2 or 4: NxN interleaved rendering.", choices=(1, 2, 4)),
    Setting("ssao.path", "choice", "auto", "compute: compute shaders; raster: fragment shaders and MRTs as in the talk. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("raster", "compute"), auto=True),
    Setting("ssao.layer_fetch", "choice", "auto", "How the compute path's interleaved AO step reads the deinterleaved depth: texture (texelFetch of the layer array, the texture units) or buffer (storage-buffer loads, the load/store units). Raster and full-res ignore it. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("texture", "buffer"), auto=True),
    Setting("ssao.fused_interleave", "bool", "auto", "Compute path, 2x2/4x4: the AO step stores each layer texel straight to its full-res pixel (STEP 3 folded in: one dispatch fewer, no AO layers, so no ssao.ao_layers view). auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", None, None, auto=True),
    Setting("ssao.normal_fetch", "choice", "auto", "Where the interleaved AO step reads a pixel's normal: layers (deinterleaved with the depth as RGBA16F, the G-buffer's values, so a layer's AO step reads nothing full-res; issue 14), layers_oct (the same, 32-bit octahedral: half the bytes, the direction within ~1e-4 rad: a trade auto never takes) or full (the full-res normal buffer, the stride-N fetch of before). Full-res ignores it. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("layers", "layers_oct", "full"), auto=True),
    Setting("ssao.group_shape", "choice", "auto", "Compute AO step's work-group shape, W x H invocations, chosen per interleave factor (the same AO; the bench sweeps every shape). Raster ignores it. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("auto", "8x4", "8x8", "16x4", "16x8", "32x2", "32x4"), auto=True),
    Setting("ssao.sample_order", "choice", "auto", "Order of a pixel's samples in the offset table: spiral (the Vogel index, inner first), rows (by offset y, then x), angle (around the disk). The same samples: only the fetch order (and the sum's rounding) changes; chosen per interleave factor. auto (the default): this GPU's device profile picks (app/profile.py; `psmlab calibrate`).", choices=("auto", "spiral", "rows", "angle"), auto=True),
    Setting("ssao.radius_px", "float", 96.0, "Kernel radius in full-res pixels.", 0.0, 512.0),
    Setting("ssao.samples", "int", 16, "Samples per pixel.", 4, 32),
    Setting("ssao.intensity", "float", 3.0, "AO strength.", 0.0, 4.0),
    Setting("ssao.jitter_tile", "choice", 4, "Jitter tile of the full-res baseline and of 4x4 (4: the talk's 4x4 jitter texture; 2: matches 2x2 interleaving pixel by pixel). 2x2 interleaving always uses 2.", choices=(2, 4)),
    Setting("ssao.blur", "bool", True, "Depth-aware blur of the AO (off in every accuracy comparison).", None, None),
)

SCHEMA_BY_KEY: dict[str, Setting] = {s.key: s for s in SCHEMA}
GROUPS: tuple[str, ...] = tuple(dict.fromkeys(s.group for s in SCHEMA))


def lookup(key: str, where: str = "") -> Setting:
    s = SCHEMA_BY_KEY.get(key)
    if s is None:
        prefix = f"{where}: " if where else ""
        close = [k for k in SCHEMA_BY_KEY if k.split(".")[-1] == key.split(".")[-1] or k.startswith(key.split(".")[0] + ".")]
        hint = f" (keys in that group: {', '.join(close)})" if close else f" (groups: {', '.join(GROUPS)})"
        raise SettingsError(f"{prefix}unknown setting '{key}'{hint}")
    return s


class Settings:
    """Checked values for every key of SCHEMA. Copy before editing from another thread of work."""

    def __init__(self, values: dict[str, Any] | None = None):
        self._values = {s.key: s.default for s in SCHEMA}
        self.version = 0  # counts edits, so a consumer can cache what it derives (app/profile.py's resolution)
        if values:
            self.update(values)

    def __getitem__(self, key: str):
        try:  # _values holds exactly the schema's keys (every write goes through lookup)
            return self._values[key]
        except KeyError:
            lookup(key)  # raises the message that names the key
            raise

    def get(self, key: str):
        return self[key]

    def set(self, key: str, value: Any, where: str = "") -> None:
        self.update({key: value}, where)  # (update counts the edit)

    __setitem__ = set

    def update(self, values: dict[str, Any], where: str = "") -> None:
        """All or nothing: a refused value leaves every key as it was."""
        parsed = {k: lookup(k, where).parse(v, where) for k, v in values.items()}
        check_combinations({**self._values, **parsed}, where)
        self._values.update(parsed)
        self.version += 1

    def copy(self) -> "Settings":
        out = Settings()
        out._values = dict(self._values)
        return out

    def as_dict(self, skip_unset: bool = False) -> dict[str, Any]:
        return {k: v for k, v in self._values.items() if not (skip_unset and v is None)}

    def diff(self, other: "Settings") -> set[str]:
        return {k for k in self._values if self._values[k] != other._values[k]}

    def __eq__(self, other):
        return isinstance(other, Settings) and self._values == other._values

    def __repr__(self):
        return f"Settings({self.as_dict(skip_unset=True)})"


# --- parsing from the outside world ------------------------------------------------------

def parse_assignment(text: str) -> tuple[str, Any]:
    """'psm.resolution=128' -> ('psm.resolution', 128); raises SettingsError."""
    if "=" not in text:
        raise SettingsError(f"--set {text!r}: expected KEY=VALUE (e.g. psm.resolution=128)")
    key, value = text.split("=", 1)
    key = key.strip()
    s = lookup(key, "--set")
    if s.nullable and value.strip().lower() in ("", "scene", "none"):
        return key, None
    return key, s.parse(value, "--set")


def layered_settings(scene_values: dict, *, sweep: dict | None = None, sweep_where: str = "",
                     preset=None, assignments: Iterable[str] = (), time: float | None = None,
                     size: str | None = None) -> Settings:
    """The one layering of settings, lowest first: schema defaults < the scene file's
    [settings] (``scene_values``, already checked) < a bench sweep's configuration < the
    preset file < ``--set`` assignments < ``--time`` / ``--size``. The CLI, the bench and the
    window all build their settings here; the window's UI edits go on top of the result."""
    out = Settings()
    out.update(scene_values)
    if sweep:
        out.update(sweep, where=sweep_where)
    if preset:
        out = load_preset(preset, out)
    out = apply_assignments(out, assignments or ())
    if time is not None:
        out.set("render.time", time, "--time")
    if size:
        out.set("render.size", size, "--size")
    return out


def apply_assignments(settings: Settings, assignments: Iterable[str]) -> Settings:
    out = settings.copy()
    for a in assignments:
        k, v = parse_assignment(a)
        out._values[k] = v
    check_combinations(out._values, "--set")
    return out


def check_combinations(values: dict[str, Any], where: str = "") -> None:
    """Refuse values that are each allowed but not together (issue 36): psm.coverage_tiles is
    at most psm.resolution (a coverage tile is at least one PSM texel)."""
    tiles, n = values.get("psm.coverage_tiles"), values.get("psm.resolution")
    if tiles is not None and n is not None and tiles > n:
        prefix = f"{where}: " if where else ""
        raise SettingsError(f"{prefix}setting 'psm.coverage_tiles' = {tiles} is not allowed with 'psm.resolution' = {n}: "
                            "psm.coverage_tiles is at most psm.resolution (lower psm.coverage_tiles or raise psm.resolution)")


def flatten_table(table: dict, prefix: str = "") -> dict[str, Any]:
    """{'psm': {'resolution': 128}} -> {'psm.resolution': 128}; dotted keys pass as they are."""
    flat: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            flat.update(flatten_table(v, key + "."))
        else:
            flat[key] = v
    return flat


def read_toml(path, what: str = "file") -> dict:
    """Read a TOML file; a missing file, a folder or a syntax error is a SettingsError naming it."""
    path = Path(path)
    try:  # stat() itself refuses some names: one over NAME_MAX (255 bytes), a loop of links
        exists, is_dir = path.exists(), path.is_dir()
    except OSError as exc:
        raise SettingsError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if not exists:
        raise SettingsError(f"{path}: no such {what}")
    if is_dir:
        raise SettingsError(f"{path}: is a directory, expected a TOML {what}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SettingsError(f"{path}: cannot read {what}: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        # tomllib's message already ends with "(at line L, column C)".
        raise SettingsError(f"{path}: TOML syntax error: {exc}") from None
    except ValueError as exc:  # tomllib lets int() refuse integers of more than 4300 digits
        raise SettingsError(f"{path}: a number in the file is out of range: {exc}") from None


def settings_from_table(table: dict, where: str) -> dict[str, Any]:
    """Check a settings table (nested or dotted keys); returns {key: parsed value}."""
    if not isinstance(table, dict):
        raise SettingsError(f"{where}: expected a table of settings")
    flat = flatten_table(table)
    return {k: lookup(k, where).parse(v, f"{where}, key '{k}'") for k, v in flat.items()}


def load_preset(path, base: Settings | None = None) -> Settings:
    """A preset is a TOML file of settings (nested tables by group, or dotted keys)."""
    table = read_toml(path, "preset")
    if "settings" in table and isinstance(table["settings"], dict) and len(table) == 1:
        table = table["settings"]
    out = (base or Settings()).copy()
    out.update(settings_from_table(table, str(path)))
    return out


def to_toml(settings: Settings, header: str = "") -> str:
    """Serialize every set key, grouped by table. Small and exact for this schema's types."""
    lines = [f"# {line}" for line in header.splitlines()]
    values = settings.as_dict(skip_unset=True)
    for group in GROUPS:
        keys = [s.key for s in SCHEMA if s.group == group and s.key in values]
        if not keys:
            continue
        lines.append(f"\n[{group}]")
        for key in keys:
            lines.append(f"{key.split('.', 1)[1]} = {_toml_value(SCHEMA_BY_KEY[key], values[key])}")
    return "\n".join(lines).lstrip("\n") + "\n"


def _toml_value(s: Setting, v) -> str:
    if s.auto and v == "auto":
        return '"auto"'
    if s.kind == "bool":
        return "true" if v else "false"
    if s.kind == "size":
        return f'"{v[0]}x{v[1]}"'
    if s.kind == "vec3":
        return "[" + ", ".join(repr(float(c)) for c in v) + "]"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        return repr(v)
    return str(v)


def save_preset(settings: Settings, path, header: str = "psmlab preset") -> Path:
    return atomic_write_text(path, to_toml(settings, header))


def schema_markdown() -> str:
    """The schema as a Markdown table (the README's settings reference is made from this)."""
    rows = ["| key | allowed | default | meaning |", "| --- | --- | --- | --- |"]
    for s in SCHEMA:
        default = "scene" if s.default is None else (_toml_value(s, s.default))
        rows.append(f"| `{s.key}` | {s.allowed()} | {default} | {s.doc} |")
    return "\n".join(rows)
