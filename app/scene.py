"""Scene files (TOML) -> plain data, and the particles as a deterministic function of (seed, time).

A scene has a camera, one directional light, opaque receivers (a ground plane and boxes) and
one or more particle emitters. Particles are soft discs (facing the viewer when drawn, facing
the light when they cast shadows) whose opacity at distance d from the centre is

    alpha(d) = alpha * (1 - (d/r)^2)^2   for d < r,   0 beyond.

The exact shadow reference (app/reference/transmittance.py) and every shader use this
falloff (shaders/common/particle.glsl). There is no physics: a particle's position at time t
is p0 + motion * (sin(w.x t + phase.x), 0.5 sin(w.y t + phase.y), cos(w.z t + phase.z)), with
p0, w and phase hashed from (the emitter's seed, the particle's index), so a capture at time t
is reproducible bit for bit on one machine. An emitter of kind "plume" adds a rising, spreading,
fading plume from a moving emitter. The closed form itself is app/particles/closed_form.py (the
same in shaders/particles/closed_form.glsl, which the GPU evaluates every frame).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import SceneError, SettingsError
from app.particles import closed_form
from app.particles.closed_form import KINDS
from app.settings import MAX_PARTICLES, Settings, layered_settings, read_toml, settings_from_table


@dataclass(frozen=True)
class Camera:
    target: tuple = (0.0, 1.0, 0.0)
    distance: float = 14.0
    yaw_deg: float = 35.0
    pitch_deg: float = 22.0
    fov_y_deg: float = 50.0
    near: float = 0.1
    far: float = 300.0


@dataclass(frozen=True)
class Light:
    direction: tuple = (-0.45, -1.0, -0.35)  # the way light travels
    color: tuple = (1.0, 0.96, 0.9)


@dataclass(frozen=True)
class Box:
    center: tuple
    size: tuple
    albedo: tuple = (0.7, 0.7, 0.7)


@dataclass(frozen=True)
class Emitter:
    count: int = 8192
    center: tuple = (0.0, 3.0, 0.0)
    extent: tuple = (3.0, 1.5, 3.0)  # half-sizes of the spawn volume
    shape: str = "sphere"  # "sphere" (an ellipsoid of half-axes extent) or "box"
    radius: float = 0.35
    alpha: float = 0.15
    color: tuple = (0.85, 0.85, 0.9)
    seed: int = 1
    motion: float = 0.15  # drift amplitude in world units
    kind: str = "drift"  # "drift" (around a spawn point) or "plume" (app/particles/closed_form.py)
    # plume only: the particles rise and their puff grows with age; the emitter circles its centre
    rise_speed: float = 1.0  # world units per second of age
    lifetime: float = 4.0  # seconds from birth to fade-out
    spread: float = 0.3  # growth of the puff's half-size, world units per second of age
    path_radius: float = 0.0  # world units: the circle the emitter moves on
    path_speed: float = 0.0  # radians per second along that circle


@dataclass(frozen=True)
class Scene:
    path: str
    camera: Camera
    light: Light
    ground_size: float
    ground_albedo: tuple
    boxes: tuple
    emitters: tuple
    settings: dict = field(default_factory=dict)  # the file's [settings] table, checked

    def receiver_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World (min, max) of the ground and the boxes; read-only arrays, computed once."""
        bounds = self.__dict__.get("_receiver_bounds")  # a frozen dataclass: cached by hand
        if bounds is None:
            h = self.ground_size / 2
            lo = np.array([-h, 0.0, -h])
            hi = np.array([h, 0.0, h])
            for b in self.boxes:
                c, s = np.array(b.center), np.array(b.size) / 2
                lo, hi = np.minimum(lo, c - s), np.maximum(hi, c + s)
            lo.flags.writeable = hi.flags.writeable = False
            bounds = self.__dict__["_receiver_bounds"] = (lo, hi)
        return bounds


# A Particles' radius is constant over a few runs (one per emitter); per-run reductions then
# stand in for per-particle ones. More runs than this: the per-particle path.
MAX_RADIUS_RUNS = 16


@dataclass
class Particles:
    """What the renderer draws and what the shadow reference integrates, exactly.

    ``records``, ``axes`` and ``runs`` are derived views a producer may hand over (the
    ParticleSystem does); left None, they are built on first use and kept, so the arrays must
    not change afterwards.
    """

    position: np.ndarray  # (N,3) float32, world
    radius: np.ndarray  # (N,) float32
    alpha: np.ndarray  # (N,) float32
    color: np.ndarray  # (N,3) float32
    records: np.ndarray | None = None  # (N,8) float32, gpu_records()
    axes: np.ndarray | None = None  # (3,N) float32, position per axis, each contiguous
    runs: tuple | None = None  # what radius_runs() returns, () for "too many runs"
    _extremes: tuple | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def count(self) -> int:
        return int(len(self.position))

    def gpu_records(self) -> np.ndarray:
        """(N, 8) float32: vec4(position, radius), vec4(color, alpha) per particle."""
        if self.records is None:
            out = np.empty((self.count, 8), dtype=np.float32)
            out[:, 0:3] = self.position
            out[:, 3] = self.radius
            out[:, 4:7] = self.color
            out[:, 7] = self.alpha
            self.records = out
        return self.records

    def position_axes(self) -> np.ndarray:
        """(3, N): x, y and z of every particle (position's dtype), each row contiguous."""
        if self.axes is None:
            self.axes = np.ascontiguousarray(np.asarray(self.position).reshape(-1, 3).T)
        return self.axes

    def radius_runs(self) -> tuple | None:
        """((start, stop, radius), ...): consecutive particles of one radius, or None when
        there are more than MAX_RADIUS_RUNS of them."""
        if self.runs is None:
            self.runs = radius_runs(self.radius)
        return self.runs or None

    def run_extremes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Per radius run, the (runs, 3) min and max of position; None without runs."""
        runs = self.radius_runs()
        if runs is None:
            return None
        if self._extremes is None:
            axes, starts = self.position_axes(), [run[0] for run in runs]
            self._extremes = (np.minimum.reduceat(axes, starts, axis=1).T, np.maximum.reduceat(axes, starts, axis=1).T)
        return self._extremes

    def conservative_bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """A world (min, max) that holds every particle's sphere: here bounds(); a frame's lazy
        particles (app/particles/lazy.py) answer from their emitters without evaluating them."""
        return self.bounds()

    def max_alpha(self) -> float:
        """The largest particle alpha (0 without particles)."""
        return float(np.max(self.alpha[: self.count])) if self.count else 0.0

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """World (min, max) float64 of every particle's sphere: min(p - r), max(p + r)."""
        if self.count == 0:
            return None
        extremes = self.run_extremes()
        if extremes is None:
            r = self.radius[:, None].astype(np.float64)
            p = self.position.astype(np.float64)
            return (p - r).min(axis=0), (p + r).max(axis=0)
        # Rounding is monotonic, so over a run of one radius r, min(p - r) = min(p) - r exactly.
        r = np.array([run[2] for run in self.radius_runs()], np.float64)[:, None]
        lo, hi = extremes
        return (lo.astype(np.float64) - r).min(axis=0), (hi.astype(np.float64) + r).max(axis=0)


def radius_runs(radius) -> tuple:
    """((start, stop, radius), ...) of consecutive bit-equal radii; () when there are more than
    MAX_RADIUS_RUNS (or no particles)."""
    r = np.ascontiguousarray(radius).reshape(-1)
    if len(r) == 0 or r.dtype.kind != "f":
        return ()
    bits = r.view(f"u{r.itemsize}")
    cuts = np.flatnonzero(bits[1:] != bits[:-1]) + 1
    if len(cuts) >= MAX_RADIUS_RUNS:
        return ()
    edges = [0, *cuts.tolist(), len(r)]
    return tuple((a, b, r[a]) for a, b in zip(edges[:-1], edges[1:]))


# The keys of an emitter table that only a plume takes.
PLUME_KEYS = ("rise_speed", "lifetime", "spread", "path_radius", "path_speed")


# --- validation of the TOML tables ---------------------------------------------------------

class _Table:
    """Reads one TOML table, refusing unknown keys, wrong types and non-finite numbers."""

    def __init__(self, data: Any, where: str, allowed: set[str]):
        if not isinstance(data, dict):
            raise SceneError(f"{where}: expected a table, got {type(data).__name__}")
        unknown = set(data) - allowed
        if unknown:
            raise SceneError(f"{where}: unknown key '{sorted(unknown)[0]}' (allowed: {', '.join(sorted(allowed))})")
        self.data, self.where = data, where

    def number(self, key, default, lo=-math.inf, hi=math.inf, integer=False):
        v = self.data.get(key, default)
        bad = not _finite_number(v) or (integer and not float(v).is_integer()) or not (lo <= v <= hi)
        if bad:
            kind = "an integer" if integer else "a finite number"
            raise SceneError(f"{self.where}: '{key}' = {v!r} is not allowed: expected {kind} in [{lo:g}, {hi:g}]")
        return int(v) if integer else float(v)

    def vec(self, key, default, n=3, lo=-1e6, hi=1e6, nonzero=False):
        v = self.data.get(key, default)
        ok = isinstance(v, (list, tuple)) and len(v) == n and all(
            _finite_number(c) and lo <= c <= hi for c in v)
        if ok and nonzero:
            ok = sum(float(c) ** 2 for c in v) >= 1e-12  # the settings' rule (app/settings.py: vec3)
        if not ok:
            extra = ", not all zero: a squared length of at least 1e-12 (a length of at least 1e-6)" if nonzero else ""
            raise SceneError(f"{self.where}: '{key}' = {v!r} is not allowed: expected {n} finite numbers in [{lo:g}, {hi:g}]{extra}")
        return tuple(float(c) for c in v)

    def choice(self, key, default, choices):
        v = self.data.get(key, default)
        if v not in choices:
            raise SceneError(f"{self.where}: '{key}' = {v!r} is not allowed: expected one of {', '.join(map(repr, choices))}")
        return v


def _finite_number(v) -> bool:
    """A TOML int or float that is finite as a float (TOML integers can exceed float range)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _list_of_tables(data, key, where) -> list:
    v = data.get(key, [])
    if not isinstance(v, list):
        raise SceneError(f"{where}: '{key}' must be an array of tables ([[{key}]])")
    return v


def load_scene(path) -> Scene:
    path = Path(path)
    try:
        data = read_toml(path, "scene file")
    except SettingsError as exc:
        raise SceneError(str(exc)) from None
    return scene_from_dict(data, str(path))


def scene_from_dict(data: dict, where: str = "<scene>") -> Scene:
    top = _Table(data, where, {"camera", "light", "ground", "boxes", "emitters", "settings", "name", "description"})
    cam = _Table(data.get("camera", {}), f"{where} [camera]", {"target", "distance", "yaw", "pitch", "fov", "near", "far"})
    d = Camera()
    near = cam.number("near", d.near, 1e-4, 1e4)
    camera = Camera(
        target=cam.vec("target", d.target),
        distance=cam.number("distance", d.distance, 1e-3, 1e5),
        yaw_deg=cam.number("yaw", d.yaw_deg, -1e4, 1e4),
        pitch_deg=cam.number("pitch", d.pitch_deg, -89.9, 89.9),
        fov_y_deg=cam.number("fov", d.fov_y_deg, 1.0, 170.0),
        near=near,
        far=cam.number("far", d.far, near * 1.001, 1e7),
    )
    li = _Table(data.get("light", {}), f"{where} [light]", {"direction", "color"})
    light = Light(direction=li.vec("direction", Light.direction, nonzero=True), color=li.vec("color", Light.color, lo=0, hi=100))
    gr = _Table(data.get("ground", {}), f"{where} [ground]", {"size", "albedo"})
    ground_size = gr.number("size", 40.0, 1e-3, 1e5)
    ground_albedo = gr.vec("albedo", (0.62, 0.6, 0.56), lo=0, hi=1)

    boxes = []
    for i, b in enumerate(_list_of_tables(data, "boxes", where)):
        t = _Table(b, f"{where} [[boxes]] #{i + 1}", {"center", "size", "albedo"})
        boxes.append(Box(center=t.vec("center", None), size=t.vec("size", None, lo=1e-4), albedo=t.vec("albedo", Box.albedo, lo=0, hi=1)))

    emitters = []
    total = 0
    for i, e in enumerate(_list_of_tables(data, "emitters", where)):
        t = _Table(e, f"{where} [[emitters]] #{i + 1}", {"count", "center", "extent", "shape", "radius", "alpha", "color", "seed", "motion", "kind", *PLUME_KEYS})
        de = Emitter()
        kind = t.choice("kind", de.kind, KINDS)
        stray = [k for k in PLUME_KEYS if k in e] if kind != "plume" else []
        if stray:
            raise SceneError(f"{t.where}: '{stray[0]}' applies to kind = \"plume\" only (this emitter's kind is {kind!r})")
        em = Emitter(
            kind=kind,
            rise_speed=t.number("rise_speed", de.rise_speed, 0.0, 1e3),
            lifetime=t.number("lifetime", de.lifetime, 1e-2, 1e4),
            spread=t.number("spread", de.spread, 0.0, 1e3),
            path_radius=t.number("path_radius", de.path_radius, 0.0, 1e5),
            path_speed=t.number("path_speed", de.path_speed, -1e3, 1e3),
            count=t.number("count", de.count, 0, MAX_PARTICLES, integer=True),
            center=t.vec("center", de.center),
            extent=t.vec("extent", de.extent, lo=0, hi=1e5),
            shape=t.choice("shape", de.shape, ("sphere", "box")),
            radius=t.number("radius", de.radius, 1e-4, 100.0),
            alpha=t.number("alpha", de.alpha, 0.0, 1.0),
            color=t.vec("color", de.color, lo=0, hi=1),
            seed=t.number("seed", de.seed, 0, 2**31 - 1, integer=True),
            motion=t.number("motion", de.motion, 0.0, 1e3),
        )
        total += em.count
        emitters.append(em)
    if total > MAX_PARTICLES:
        raise SceneError(f"{where}: the emitters hold {total} particles in all; at most {MAX_PARTICLES} are allowed")

    try:
        settings = settings_from_table(data.get("settings", {}), f"{where} [settings]")
    except SettingsError as exc:
        raise SceneError(str(exc)) from None
    return Scene(where, camera, light, ground_size, ground_albedo, tuple(boxes), tuple(emitters), settings)


# --- particles ----------------------------------------------------------------------------

# The settings effective_emitters reads (a renderer remakes its particles when one changes).
EMITTER_SETTINGS = ("particles.count", "particles.radius", "particles.alpha", "particles.seed")


def effective_emitters(scene: Scene, settings: Settings) -> list[Emitter]:
    """The scene's emitters with the particles.* overrides of the settings applied: the
    EMITTER_SETTINGS, no others."""
    out = list(scene.emitters)
    count = settings["particles.count"]
    if count is not None and out:
        scene_total = sum(e.count for e in out)
        weights = np.array([e.count for e in out], np.float64)
        weights = weights / weights.sum() if scene_total > 0 else np.full(len(out), 1 / len(out))
        counts = np.floor(weights * count).astype(np.int64)
        counts[0] += count - int(counts.sum())  # the remainder goes to the first emitter
        out = [_replace(e, count=int(c)) for e, c in zip(out, counts)]
    for key, attr in (("particles.radius", "radius"), ("particles.alpha", "alpha")):
        if settings[key] is not None:
            out = [_replace(e, **{attr: settings[key]}) for e in out]
    if settings["particles.seed"] is not None:
        out = [_replace(e, seed=settings["particles.seed"] + i) for i, e in enumerate(out)]
    return out


def _replace(e: Emitter, **kw) -> Emitter:
    return Emitter(**{**e.__dict__, **kw})


class ParticleSystem:
    """The particles of some emitters as a closed form of (seed, index, time), the numpy
    reference of the GPU simulation (app/particles/closed_form.py). The per-particle constants
    are drawn on the first at(), not before: a renderer whose frame never asks for numpy
    particles does no per-particle work on the CPU."""

    def __init__(self, emitters: list[Emitter]):
        self.emitters = list(emitters)
        self.count = sum(e.count for e in self.emitters)
        self._own = None  # at(reuse=True)'s buffers: (records, axes, scratch)

    @cached_property
    def conservative_bounds(self):
        """World (min, max) that holds every particle's sphere at every time, from the emitters
        alone (closed_form.emitters_bounds); None without particles. Made once per system."""
        return closed_form.emitters_bounds(self.emitters)

    @cached_property
    def max_alpha(self) -> float:
        """The emitters' largest alpha: a plume's particles fade below theirs, never above."""
        return max((e.alpha for e in self.emitters if e.count), default=0.0)

    @cached_property
    def _constants(self):
        """(runs, radius, alpha, color, base (3,N), freq, phase, amp, plumes): drift particles
        have base = p0; a plume's base is written by at() (its (slice, emitter, spawn, birth))."""
        cat = lambda xs, shape: np.concatenate(xs).astype(np.float32) if xs else np.zeros(shape, np.float32)
        base, freq, phase, amp, radius, alpha, color, plumes = [], [], [], [], [], [], [], []
        start = 0
        for e in self.emitters:
            n, c = e.count, closed_form.emitter_constants(e)
            base.append(closed_form.drift_base(e, c["spawn"]) if e.kind == "drift" else np.zeros((3, n), np.float32))
            if e.kind == "plume":
                plumes.append((slice(start, start + n), e, c["spawn"], c["birth"]))
            freq.append(c["freq"])
            phase.append(c["phase"])
            amp.append(np.full(n, e.motion, np.float32))
            radius.append(np.full(n, e.radius))
            alpha.append(np.full(n, e.alpha))
            color.append(np.tile(np.asarray(e.color), (n, 1)))
            start += n
        per_axis = lambda xs: np.ascontiguousarray(np.concatenate(xs, axis=1) if xs else np.zeros((3, 0), np.float32))
        radius = cat(radius, (0,))
        return (radius_runs(radius), radius, cat(alpha, (0,)), cat(color, (0, 3)), per_axis(base), per_axis(freq),
                per_axis(phase), cat(amp, (0,)), plumes)

    def _buffers(self, reuse: bool):
        if reuse and self._own is not None:
            return self._own
        _runs, radius, alpha, color = self._constants[:4]
        # The GPU records with everything but the position (and a plume's alpha), which at() fills in.
        records = Particles(np.zeros((self.count, 3), np.float32), radius, alpha.copy(), color).gpu_records()
        buffers = (records, np.empty((3, self.count), np.float32), np.empty((3, min(self.count, UPDATE_BLOCK)), np.float32))
        if reuse:
            self._own = buffers
        return buffers

    def at(self, time: float, reuse: bool = False) -> Particles:
        """The particles at ``time``. With ``reuse`` the arrays are this system's own, rewritten
        by its next at(reuse=True): no allocation, for a renderer that draws one frame at a time."""
        runs, radius, _alpha, color, base, freq, phase, amp, plumes = self._constants
        records, axes, scratch = self._buffers(reuse)
        for start in range(0, self.count, UPDATE_BLOCK):  # blocks: the temporaries stay in cache
            cut = slice(start, min(start + UPDATE_BLOCK, self.count))
            wave = closed_form.drift_wave(freq[:, cut], phase[:, cut], time, amp[cut], out=scratch[:, : cut.stop - start])
            np.add(base[:, cut], wave, out=axes[:, cut])
            if not plumes:
                records[cut, 0:3] = axes[:, cut].T
        for cut, e, spawn, birth in plumes:
            position, alpha = closed_form.plume_base(e, spawn, birth, time)
            axes[:, cut] += position
            records[cut, 7] = alpha
        if plumes:
            records[:, 0:3] = axes.T
        return Particles(records[:, 0:3], radius, records[:, 7], color, records=records, axes=axes, runs=runs)


# Particles per block of ParticleSystem.at: a block's float32 temporaries stay in the CPU caches.
UPDATE_BLOCK = 1 << 15


def particles_at(scene: Scene, settings: Settings, time: float | None = None) -> Particles:
    t = settings["render.time"] if time is None else time
    return ParticleSystem(effective_emitters(scene, settings)).at(t)


def light_direction(scene: Scene, settings: Settings) -> np.ndarray:
    """Unit vector of the way light travels (from the light into the scene), float64."""
    d = settings["light.direction"] or scene.light.direction
    d = np.asarray(d, np.float64)
    return d / np.linalg.norm(d)


def scene_settings(scene: Scene) -> Settings:
    """Settings of the scene alone: the schema's defaults under the scene file's [settings]
    (the lowest layers of app.settings.layered_settings)."""
    return layered_settings(scene.settings)
