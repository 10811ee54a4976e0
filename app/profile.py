"""`auto`: the settings that choose only *how* a result is computed, resolved per GPU.

A *path key* (``PATH_KEYS``) changes no output beyond what the tests hold equal (bit for bit, or
within rounding), except the particle path (``particles.blend``, ``particles.resolution``),
which is a trade taken only within ``PARTICLE_ERROR_BAR`` of the full-res raster draw. Each
defaults to ``auto``, which resolves from a **device profile**: a small TOML keyed by the GL
renderer string, holding for each key the value measured fastest there and the times that
decided it (``psmlab calibrate`` measures one: app/bench/calibrate.py).

Where profiles are looked for, first match wins: the user's config directory
(``$XDG_CONFIG_HOME/psmlab/profiles/*.toml``, default ``~/.config``), then the ones psmlab ships
(``assets/profiles/*.toml``). A profile for another renderer string is ignored.

The built-in rule, for a GPU without a profile (``BUILTIN_RULE``): take the shipped profile of
the same kind of device (a software rasterizer: llvmpipe, softpipe, swrast; or a hardware GPU)
measured most recently; where there is none, the reference value of each key (the talk's path,
``PathKey.reference``). A profile that cannot be read (malformed, a key or value no longer
allowed) is refused whole with a message naming the file and key, and the rule above is used.
"""
from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.errors import PsmlabError
from app.ssao.params import TUNED_GROUP_SHAPE, TUNED_SAMPLE_ORDER

PROFILE_VERSION = 1
ASSET_PROFILES = Path(__file__).resolve().parent.parent / "assets" / "profiles"
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software rasterizer")
# The particle path's bar against the full-res raster draw, where particles cover (1/255 of the
# final 8-bit image, max over RGB): the mean and the 99th percentile.
PARTICLE_ERROR_BAR = {"mean": 0.5, "p99": 2.0}
BUILTIN_RULE = ("no profile for this GPU: the shipped profile of the same kind of device (software "
                "rasterizer or hardware GPU) measured most recently, else each key's reference value")


class ProfileError(PsmlabError):
    """A device profile that cannot be used (names the file and the key)."""


@dataclass(frozen=True)
class PathKey:
    """A setting whose value only chooses how a result is computed."""

    key: str
    reference: Any                 # the reference path (the talk's), taken where nothing was measured
    candidates: tuple              # the values auto may choose: equal output as the tests hold it
    scopes: tuple[str, ...]        # timer scopes (or prefixes ending in '.') whose sum decides it
    context: dict = field(default_factory=dict)  # the settings under which it matters (calibrate measures there)
    per: str | None = None         # chosen per value of this key (ssao.interleave)
    trade: bool = False            # chosen within PARTICLE_ERROR_BAR, not at equal output
    why: str = ""                  # what "equal output" means for it

    def reference_for(self, settings) -> Any:
        if self.per is None:
            return self.reference
        return self.reference[settings[self.per]] if isinstance(self.reference, dict) else self.reference


_COMPUTE_SCREEN = {"render.gbuffer_path": "compute", "render.composite_path": "compute", "render.output_path": "compute"}
_SSAO_COMPUTE = {"ssao.enabled": True, "ssao.path": "compute"}
_INTERLEAVED = {**_SSAO_COMPUTE, "ssao.interleave": 4}

PATH_KEYS: tuple[PathKey, ...] = (
    PathKey("render.gbuffer_path", "fragment", ("fragment", "compute"), ("geometry",),
            why="the same coverage and depth; the 8-bit image within 1 step"),
    PathKey("render.composite_path", "fragment", ("fragment", "compute"), ("composite",), why="the same image"),
    PathKey("render.output_path", "fragment", ("fragment", "compute"), ("output",), why="the same image"),
    PathKey("render.screen_group_shape", "8x8", ("8x8", "16x8", "16x16"), ("geometry", "composite", "output"),
            context=_COMPUTE_SCREEN, why="a work-group shape: the same image"),
    PathKey("ssao.path", "raster", ("raster", "compute"), ("ssao.",), context={"ssao.enabled": True},
            why="the AO within 2e-3"),
    PathKey("ssao.normal_fetch", "layers", ("layers", "full"), ("ssao.",), context=_INTERLEAVED,
            why="the same normals (layers_oct is a trade of 1e-4 rad: never chosen by auto)"),
    PathKey("ssao.layer_fetch", "texture", ("texture", "buffer"), ("ssao.",), context=_INTERLEAVED,
            why="the same depth values"),
    PathKey("ssao.fused_interleave", False, (False, True), ("ssao.",), context=_INTERLEAVED, why="the same AO"),
    PathKey("ssao.group_shape", {n: "x".join(map(str, wh)) for n, wh in TUNED_GROUP_SHAPE.items()}, ("8x4", "8x8", "16x4", "16x8", "32x2", "32x4"),
            ("ssao.ao",), context=_SSAO_COMPUTE, per="ssao.interleave", why="a work-group shape: the same AO"),
    PathKey("ssao.sample_order", dict(TUNED_SAMPLE_ORDER), ("spiral", "rows", "angle"), ("ssao.ao",),
            context=_SSAO_COMPUTE, per="ssao.interleave", why="the same samples summed in another order"),
    PathKey("psm.voxelize", "raster", ("raster", "compute", "binned"), ("psm.",), context={"psm.mode": "psm"},
            why="the same texels (compute and binned bit for bit)"),
    PathKey("psm.clear", "compute", ("compute", "raster"), ("psm.",), context={"psm.mode": "psm", "psm.voxelize": "raster"},
            why="the same cleared array"),
    PathKey("psm.map_accumulate", "raster", ("raster", "binned"), ("psm.",), context={"psm.mode": "fom"},
            why="the same sums within float32 rounding"),
    PathKey("particles.expand", "geometry", ("geometry", "vertex"), ("particles.draw",),
            context={"particles.blend": "raster", "particles.resolution": "full", "psm.fetch": "pixel"},
            why="the same triangles (rasterizer rounding)"),
    PathKey("particles.upsample_path", "fragment", ("fragment", "compute"), ("particles.upsample",),
            context={"particles.blend": "raster", "particles.resolution": "half"}, why="within a float16 step"),
    PathKey("particles.blend", "raster", ("raster", "tiled"), ("particles.",), trade=True,
            why=f"within mean {PARTICLE_ERROR_BAR['mean']}/255, p99 {PARTICLE_ERROR_BAR['p99']}/255 of the full-res raster draw"),
    PathKey("particles.resolution", "full", ("full", "half", "quarter"), ("particles.",), trade=True,
            why=f"within mean {PARTICLE_ERROR_BAR['mean']}/255, p99 {PARTICLE_ERROR_BAR['p99']}/255 of the full-res raster draw"),
)
PATH_KEY_BY_NAME: dict[str, PathKey] = {p.key: p for p in PATH_KEYS}
AUTO = "auto"


def value_text(v) -> str:
    """A setting's value as text, a bool as TOML and --set spell it (true / false)."""
    return str(v).lower() if isinstance(v, bool) else str(v)


def at_reference(values: dict, key: str) -> bool:
    """Whether a bench row's per-interleave key (ssao.group_shape, ssao.sample_order) is at its
    reference: "auto" in a document written before auto resolved per GPU, or the value itself."""
    v = values.get(key)
    return v == AUTO or v == PATH_KEY_BY_NAME[key].reference_for(values)


def is_software(renderer: str) -> bool:
    r = renderer.lower()
    return any(name in r for name in SOFTWARE_RENDERERS)


@dataclass
class Choice:
    """What a profile holds for one key: the value (or per-value map), and what decided it."""

    value: Any                           # a value, or {per value: value} where the key has ``per``
    decided_by: str = ""
    ms: dict = field(default_factory=dict)  # {candidate as text: GPU ms} (per: {per value: {...}})
    note: str = ""

    def value_for(self, pk: PathKey, settings) -> Any:
        if pk.per is None:
            return self.value
        return self.value.get(settings[pk.per], pk.reference_for(settings))


@dataclass
class DeviceProfile:
    renderer: str
    path: Path | None = None
    vendor: str = ""
    version: str = ""
    date: str = ""
    commit: str = ""
    command: str = ""
    method: str = ""
    size: tuple = ()
    choices: dict[str, Choice] = field(default_factory=dict)

    @property
    def software(self) -> bool:
        return is_software(self.renderer)

    def to_toml(self) -> str:
        lines = ["# psmlab device profile: the value `auto` resolves to on this GPU, and the times that decided it.",
                 "# Made by the command below; psmlab calibrate measures it again.",
                 f"version = {PROFILE_VERSION}", "", "[device]"]
        for k in ("renderer", "vendor", "version", "date", "commit", "command", "method"):
            lines.append(f"{k} = {_toml(getattr(self, k) if k != 'version' else self.version)}")
        if self.size:
            lines.append(f"size = \"{self.size[0]}x{self.size[1]}\"")
        for key in [p.key for p in PATH_KEYS if p.key in self.choices]:
            c = self.choices[key]
            lines += ["", f'[choices."{key}"]']
            if isinstance(c.value, dict):
                lines.append("value = { " + ", ".join(f'"{k}" = {_toml(v)}' for k, v in c.value.items()) + " }")
            else:
                lines.append(f"value = {_toml(c.value)}")
            lines.append(f"decided_by = {_toml(c.decided_by)}")
            if c.note:
                lines.append(f"note = {_toml(c.note)}")
            if c.ms:
                lines.append("ms = { " + ", ".join(f'"{k}" = {_ms_toml(v)}' for k, v in c.ms.items()) + " }")
        return "\n".join(lines) + "\n"


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _ms_toml(v) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f'"{k}" = {_ms_toml(x)}' for k, x in v.items()) + " }"
    return "nan" if v is None else repr(round(float(v), 4))


def _value_from_text(pk: PathKey, text, where: str):
    """A profile's value for ``pk`` (TOML gives str or bool), checked against its candidates."""
    for c in pk.candidates:
        if c == text or str(c).lower() == str(text).lower():
            return c
    raise ProfileError(f"{where}: {pk.key} = {text!r} is not a value auto may choose "
                       f"(allowed: {', '.join(str(c) for c in pk.candidates)}); the built-in rule is used")


def parse_profile(table: dict, path: Path | None = None) -> DeviceProfile:
    """A profile from its TOML table; anything unknown or no longer allowed is a ProfileError
    naming the file and the key."""
    name = str(path) if path else "profile"
    known_top = {"version", "device", "choices"}
    for k in table:
        if k not in known_top:
            raise ProfileError(f"{name}: unknown key '{k}' (a profile has {', '.join(sorted(known_top))})")
    if table.get("version") != PROFILE_VERSION:
        raise ProfileError(f"{name}: version = {table.get('version')!r}, this psmlab reads profile version "
                           f"{PROFILE_VERSION} (run psmlab calibrate again)")
    dev = table.get("device")
    if not isinstance(dev, dict) or not isinstance(dev.get("renderer"), str) or not dev["renderer"]:
        raise ProfileError(f"{name}: [device] renderer (the GL renderer string) is missing")
    known_dev = {"renderer", "vendor", "version", "date", "commit", "command", "method", "size"}
    for k in dev:
        if k not in known_dev:
            raise ProfileError(f"{name}: unknown key 'device.{k}'")
    size = ()
    if "size" in dev:
        m = re.fullmatch(r"(\d+)x(\d+)", str(dev["size"]))
        if not m:
            raise ProfileError(f"{name}: device.size = {dev['size']!r}, expected WxH")
        size = (int(m[1]), int(m[2]))
    prof = DeviceProfile(dev["renderer"], path, *(str(dev.get(k, "")) for k in ("vendor", "version", "date", "commit",
                                                                                 "command", "method")), size=size)
    choices = table.get("choices", {})
    if not isinstance(choices, dict):
        raise ProfileError(f"{name}: [choices] must be a table of settings")
    for key, entry in choices.items():
        pk = PATH_KEY_BY_NAME.get(key)
        if pk is None:
            raise ProfileError(f"{name}: choices.\"{key}\" is not a setting auto resolves "
                               f"(those are: {', '.join(PATH_KEY_BY_NAME)}); the built-in rule is used")
        where = f"{name}, choices.\"{key}\""
        if not isinstance(entry, dict) or "value" not in entry:
            raise ProfileError(f"{where}: expected a table with a value")
        for k in entry:
            if k not in ("value", "decided_by", "ms", "note"):
                raise ProfileError(f"{where}: unknown key '{k}'")
        raw = entry["value"]
        if pk.per is not None:
            if not isinstance(raw, dict):
                raise ProfileError(f"{where}: expected a value per {pk.per}, e.g. {{ \"1\" = ..., \"4\" = ... }}")
            from app.settings import SCHEMA_BY_KEY
            per = SCHEMA_BY_KEY[pk.per]
            value = {}
            for k, v in raw.items():
                try:
                    pv = per.parse(k)
                except PsmlabError:
                    raise ProfileError(f"{where}: {pk.per} = {k!r} is not allowed") from None
                value[pv] = _value_from_text(pk, v, where)
        else:
            value = _value_from_text(pk, raw, where)
        ms = entry.get("ms", {})
        if not isinstance(ms, dict):
            raise ProfileError(f"{where}: ms must be a table of candidate = milliseconds")
        prof.choices[key] = Choice(value, str(entry.get("decided_by", "")), ms, str(entry.get("note", "")))
    return prof


def load_profile(path) -> DeviceProfile:
    path = Path(path)
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ProfileError(f"{path}: cannot read the profile: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, ValueError) as exc:
        raise ProfileError(f"{path}: not a readable TOML profile: {exc}; the built-in rule is used") from None
    return parse_profile(table, path)


def user_profile_dir() -> Path:
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return Path(base) / "psmlab" / "profiles"


def profile_file_name(renderer: str) -> str:
    slug = re.sub(r"[^a-z0-9]+", "-", renderer.lower()).strip("-")[:80] or "gpu"
    return f"{slug}.toml"


def _profiles_in(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.glob("*.toml") if p.is_file())
    except OSError:
        return []


@dataclass
class Resolution:
    """Which profile ``auto`` reads on a GPU, how it was found, and what was refused on the way."""

    renderer: str
    profile: DeviceProfile | None
    how: str                      # "profile" (this GPU's), "kind" (a shipped one of its kind), "reference"
    problems: list[str] = field(default_factory=list)

    @property
    def measured_here(self) -> bool:
        return self.how == "profile"

    def describe(self) -> str:
        if self.how == "profile":
            return f"auto: this GPU's profile ({self.profile.path or 'in memory'})"
        if self.how == "kind":
            return (f"auto: no profile for '{self.renderer}'; the built-in rule takes {self.profile.renderer}'s "
                    f"({self.profile.path}); `psmlab calibrate` would measure this GPU")
        return (f"auto: no profile for '{self.renderer}' and none of its kind; the reference paths "
                f"(`psmlab calibrate` would measure this GPU)")


def find_profile(renderer: str, folders: list[Path] | None = None) -> Resolution:
    """The profile of ``renderer``: its own (user's first, then shipped), else the built-in rule."""
    folders = [user_profile_dir(), ASSET_PROFILES] if folders is None else folders
    problems: list[str] = []
    same_kind: list[DeviceProfile] = []
    shipped = {p.resolve() for p in _profiles_in(ASSET_PROFILES)}
    for folder in folders:
        for path in _profiles_in(folder):
            try:
                prof = load_profile(path)
            except ProfileError as exc:
                problems.append(str(exc))
                continue
            if prof.renderer == renderer:
                return Resolution(renderer, prof, "profile", problems)
            if path.resolve() in shipped and prof.software == is_software(renderer):
                same_kind.append(prof)
    if same_kind:
        newest = max(same_kind, key=lambda p: p.date)
        return Resolution(renderer, newest, "kind", problems)
    return Resolution(renderer, None, "reference", problems)


def resolve_value(pk: PathKey, settings, res: Resolution | None):
    choice = res.profile.choices.get(pk.key) if res is not None and res.profile is not None else None
    if choice is None:
        return pk.reference_for(settings), "reference"
    return choice.value_for(pk, settings), res.how


def resolve(settings, res: Resolution | None, only=None):
    """A copy of ``settings`` with every ``auto`` (of the keys in ``only``, where given) replaced by
    its resolved value (the original if none is), and {key: (value, origin)} for those keys."""
    autos = [pk for pk in PATH_KEYS if settings[pk.key] == AUTO and (only is None or pk.key in only)]
    if not autos:
        return settings, {}
    out = settings.copy()
    origins = {}
    # per-keys read the value they are chosen per, which is never itself auto
    for pk in autos:
        value, origin = resolve_value(pk, out, res)
        out._values[pk.key] = value
        origins[pk.key] = (value, origin)
    return out, origins


_CACHE: dict[str, Resolution] = {}


def resolution_for(ctx) -> Resolution:
    """The resolution of this context's GPU (read once per renderer string and process)."""
    renderer = str(ctx.info.get("GL_RENDERER", ""))
    res = _CACHE.get(renderer)
    if res is None:
        res = _CACHE[renderer] = find_profile(renderer)
    return res


def forget_cached() -> None:
    """After calibrate wrote a profile (or a test changed the folders): read them again."""
    _CACHE.clear()
