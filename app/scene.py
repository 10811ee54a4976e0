"""Scene files (TOML) -> plain data, and the particles as a deterministic function of (seed, time).

A scene has a camera, one directional light, opaque receivers (a ground plane and boxes) and
one or more particle emitters. Particles are soft discs (facing the viewer when drawn, facing
the light when they cast shadows) whose opacity at distance d from the centre is

    alpha(d) = alpha * (1 - (d/r)^2)^2   for d < r,   0 beyond.

The exact shadow reference (app/reference/transmittance.py) and every shader use this
falloff (shaders/common/particle.glsl). There is no physics: a particle's position at time t
is p0 + motion * (sin(w.x t + phase.x), 0.5 sin(w.y t + phase.y), cos(w.z t + phase.z)), with
p0, w and phase drawn from the emitter's seed, so a capture at time t is reproducible bit
for bit on one machine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import SceneError, SettingsError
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
            ok = sum(float(c) ** 2 for c in v) > 1e-12
        if not ok:
            extra = ", not all zero" if nonzero else ""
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
        t = _Table(e, f"{where} [[emitters]] #{i + 1}", {"count", "center", "extent", "shape", "radius", "alpha", "color", "seed", "motion"})
        de = Emitter()
        em = Emitter(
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


# Particles per block of ParticleSystem.at: a block's float32 temporaries (~10 of them) stay in
# the CPU caches, and there are few blocks (a Python loop per block, never per particle).
UPDATE_BLOCK = 1 << 15


class ParticleSystem:
    """Per-emitter constants drawn once from the seed; positions at time t are a closed form."""

    def __init__(self, emitters: list[Emitter]):
        self.emitters = list(emitters)
        base, freq, phase, amp, radius, alpha, color = [], [], [], [], [], [], []
        for e in self.emitters:
            rng = np.random.default_rng(e.seed)
            n = e.count
            if e.shape == "sphere":
                # Uniform in the unit ball: direction times cube-root radius.
                v = rng.normal(size=(n, 3))
                v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
                u = rng.random((n, 1)) ** (1.0 / 3.0)
                unit = v * u
            else:
                unit = rng.random((n, 3)) * 2.0 - 1.0
            base.append(np.asarray(e.center) + unit * np.asarray(e.extent))
            freq.append(rng.uniform(0.2, 0.8, size=(n, 3)))
            phase.append(rng.uniform(0.0, 2 * math.pi, size=(n, 3)))
            amp.append(np.full((n, 1), e.motion))
            radius.append(np.full(n, e.radius))
            alpha.append(np.full(n, e.alpha))
            color.append(np.tile(np.asarray(e.color), (n, 1)))
        cat = lambda xs, shape: np.concatenate(xs).astype(np.float32) if xs else np.zeros(shape, np.float32)
        per_axis = lambda xs: np.ascontiguousarray(cat(xs, (0, 3)).T)  # (3, N): each axis contiguous
        self.base = per_axis(base)
        self.freq = per_axis(freq)
        self.phase = per_axis(phase)
        self.amp = cat(amp, (0, 1)).reshape(-1)
        self.radius = cat(radius, (0,))
        self.alpha = cat(alpha, (0,))
        self.color = cat(color, (0, 3))
        self.runs = radius_runs(self.radius)
        self._own = None  # at(reuse=True)'s buffers: (records, axes, scratch)

    @property
    def count(self) -> int:
        return int(len(self.radius))

    def _buffers(self, reuse: bool):
        if reuse and self._own is not None:
            return self._own
        n = self.count
        # The GPU records with everything but the position, which at() fills in.
        records = Particles(np.zeros((n, 3), np.float32), self.radius, self.alpha, self.color).gpu_records()
        buffers = (records, np.empty((3, n), np.float32), np.empty((3, min(n, UPDATE_BLOCK)), np.float32))
        if reuse:
            self._own = buffers
        return buffers

    def at(self, time: float, reuse: bool = False) -> Particles:
        """The particles at ``time``. With ``reuse`` the arrays are this system's own, rewritten
        by its next at(reuse=True): no allocation, for a renderer that draws one frame at a time."""
        records, axes, wave = self._buffers(reuse)
        t = np.float32(time)
        half = np.float32(0.5)
        # Per block of particles (its temporaries stay in cache), the three axes at once, in
        # place: the float32 operations of base + amp * (offset * (1, 0.5, 1)) in the same
        # order, so positions are bit-identical to that form (x 1 is exact: only y is scaled).
        for start in range(0, self.count, UPDATE_BLOCK):
            stop = min(start + UPDATE_BLOCK, self.count)
            w = wave[:, : stop - start]
            np.multiply(self.freq[:, start:stop], t, out=w)
            np.add(w, self.phase[:, start:stop], out=w)
            np.sin(w[:2], out=w[:2])
            np.cos(w[2], out=w[2])
            np.multiply(w[1], half, out=w[1])
            np.multiply(self.amp[start:stop], w, out=w)
            out = axes[:, start:stop]
            np.add(self.base[:, start:stop], w, out=out)
            for k in range(3):
                records[start:stop, k] = out[k]
        return Particles(records[:, 0:3], self.radius, self.alpha, self.color, records=records, axes=axes, runs=self.runs)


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
