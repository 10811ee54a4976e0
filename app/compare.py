"""A/B compare: two settings sets rendered from one scene state, their images side by side or
as a signed difference, both costs, and each side's error against the exact references.

``Compare`` holds two Renderers on one GL context. They share the scene, the camera object and
the frame's time (``render`` gives both the same ``t``), so the particles, the light and the
view are the same on both sides; each keeps its own GPU resources, so editing or swapping a
side rebuilds nothing of the other. Before B's settings are taken, the GPU memory of B's
particle shadow beside A's is checked against A's ``psm.memory_budget_mb`` (``BudgetError``).

The difference image is B minus A in 8-bit units of the mean of R, G and B (so two identical
renders give exactly zero), shown through the debug views' diverging colour scale
(shaders/ui/colormap.glsl): blue where B is darker, red where it is lighter, white for none.
Errors (``errors``) are the accuracy commands' own numbers: the PSM's |T - T_ref| on the
documented point set (app/shadows/accuracy.py, as ``psmlab accuracy --suite psm`` makes them)
and the AO's mean |AO - AO_ref| over the pixels with a surface (app/ssao/reference.py). They are
computed for a ``FrozenState`` (``freeze``: both sides' settings, the time and a copy of the
camera at the moment they were asked for), so a scene that animates on meanwhile does not move
the frame being measured; they are cached by each side's settings and the camera, so asking
again while nothing changed is free.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from app.errors import GpuError
from app.renderer import Renderer
from app.scene import ParticleSystem, effective_emitters
from app.profile import resolve
from app.settings import Settings
from app.shadows.technique import MIB, technique_class

VIEWS = ("split", "diff", "a", "b")
DEFAULT_DIFF_SCALE = 32.0  # 8-bit units at the ends of the colour scale
ERROR_STEPS = ("a.psm", "a.ao", "b.psm", "b.ao")


class BudgetError(GpuError):
    """B's particle shadow does not fit the memory budget beside A's."""


def planned_memory_bytes(settings: Settings, scene, resolution=None) -> int:
    """GPU memory the particle shadow of ``settings`` will hold on ``scene``, before anything is
    allocated: its technique's ``planned_memory_bytes`` (app/shadows/technique.py; the bins of
    the binned paths included) for the particle count the settings give the scene's emitters,
    with every auto resolved as ``resolution`` (the renderer's GPU, app/profile.py) says."""
    settings = resolve(settings, resolution)[0]
    count = ParticleSystem(effective_emitters(scene, settings)).count  # the count only: nothing is evaluated
    return technique_class(settings["psm.mode"]).planned_memory_bytes(settings, int(count))


def check_fits_beside(a_bytes: int, b_settings: Settings, budget_mb: int, scene, resolution=None) -> None:
    """Refuse B when its planned particle-shadow memory and A's exceed ``budget_mb`` together."""
    need = planned_memory_bytes(b_settings, scene, resolution)
    if a_bytes + need > budget_mb * MIB:
        raise BudgetError(f"compare: B does not fit the memory budget beside A: A's particle shadow holds "
                          f"{a_bytes / MIB:.1f} MiB and B's needs {need / MIB:.1f} MiB, together over "
                          f"A's psm.memory_budget_mb={budget_mb}; lower B's psm.resolution or psm.depth, "
                          f"or raise A's psm.memory_budget_mb")


def luminance_diff(a_rgba: np.ndarray, b_rgba: np.ndarray) -> np.ndarray:
    """(H, W) float32 signed difference B - A of the mean of R, G, B, in 8-bit units."""
    a = a_rgba[..., :3].astype(np.int32).sum(axis=-1)
    b = b_rgba[..., :3].astype(np.int32).sum(axis=-1)
    return ((b - a) / 3.0).astype(np.float32)


def diverging(t: np.ndarray) -> np.ndarray:
    """COLORMAP_DIVERGING of shaders/ui/colormap.glsl on the CPU: t in [0, 1] -> RGB in [0, 1]."""
    s = 2.0 * np.clip(t, 0.0, 1.0)[..., None] - 1.0
    white = np.ones(3)
    blue, red = np.array([0.1, 0.3, 0.95]), np.array([0.9, 0.1, 0.05])
    return np.where(s < 0, white + (blue - white) * -s, white + (red - white) * s)


def diff_image(diff: np.ndarray, scale: float = DEFAULT_DIFF_SCALE) -> np.ndarray:
    """(H, W, 3) uint8: the signed difference on the diverging scale [-scale, +scale]."""
    t = 0.5 + 0.5 * diff / max(float(scale), 1e-6)
    return np.round(diverging(t) * 255.0).astype(np.uint8)


def split_image(a_rgba: np.ndarray, b_rgba: np.ndarray, divider: float = 0.5) -> np.ndarray:
    """(H, W, 3) uint8: A left of the divider (a fraction of the width), B right of it, a one-pixel
    line between them."""
    out = a_rgba[..., :3].copy()
    w = out.shape[1]
    x = int(round(np.clip(divider, 0.0, 1.0) * w))
    out[:, x:] = b_rgba[:, x:, :3]
    if 0 < x < w:
        out[:, x - 1] = 255
    return out


# Keys B takes from A every frame: B renders at A's time and size, on A's clock.
FOLLOWS_A = ("render.time", "render.size", "render.animate")


@dataclass(frozen=True)
class FrozenState:
    """What the errors are computed for: each side's settings and the camera at one frame."""

    a: Settings
    b: Settings
    camera: object  # a copy of the OrbitCamera of that frame

    @property
    def time(self) -> float:
        return float(self.a["render.time"])

    def swapped(self) -> "FrozenState":
        return FrozenState(self.b, self.a, self.camera)


LABEL_BOX_PX, LABEL_LETTER_BOX_PX, LABEL_INSET_PX = 18, 18, 4  # a side label's box: height, a letter's width, inset
LABEL_FONT_PX = 14


def label_boxes(view: str, size, divider: float = 0.5) -> list[tuple[str, tuple[int, int, int, int]]]:
    """[(label, (x, y, w, h))] of the side labels drawn over a compare image of ``size`` (w, h):
    'A' at the top left and 'B' at the top right of a split, 'B - A' over a difference, the side's
    letter over a plain side. Boxes are LABEL_BOX_PX high, top row first."""
    w, h = size
    bw = min(LABEL_LETTER_BOX_PX, w)
    if view == "split":
        x = int(round(np.clip(divider, 0.0, 1.0) * w))
        boxes = []
        if x >= bw + LABEL_INSET_PX:
            boxes.append(("A", (LABEL_INSET_PX, LABEL_INSET_PX, bw, LABEL_BOX_PX)))
        if w - x >= bw + LABEL_INSET_PX:
            boxes.append(("B", (w - LABEL_INSET_PX - bw, LABEL_INSET_PX, bw, LABEL_BOX_PX)))
        return boxes
    text = {"diff": "B - A", "a": "A", "b": "B"}[view]
    box_w = min(LABEL_LETTER_BOX_PX * (3 if view == "diff" else 1), w)
    return [(text, (LABEL_INSET_PX, LABEL_INSET_PX, box_w, LABEL_BOX_PX))]


def labelled(rgb: np.ndarray, view: str, divider: float = 0.5) -> np.ndarray:
    """A copy of the compare image ``rgb`` (H, W, 3) with its sides named (``label_boxes``):
    white text on a black box, PIL's built-in font."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(np.ascontiguousarray(rgb))
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=LABEL_FONT_PX)
    for text, (x, y, w, h) in label_boxes(view, (rgb.shape[1], rgb.shape[0]), divider):
        draw.rectangle((x, y, x + w - 1, y + h - 1), fill=(0, 0, 0))
        l, t, r, b = draw.textbbox((0, 0), text, font=font)
        draw.text((x + (w - (r - l)) // 2 - l, y + (h - (b - t)) // 2 - t), text, fill=(255, 255, 255), font=font)
    return np.asarray(img)


@dataclass
class SideErrors:
    psm: dict | None = None  # cloud_rmse, receivers_rmse, ... (a row of app.shadows.accuracy.error_table)
    ao_mean_abs: float | None = None  # mean |AO - AO_ref| over the pixels with a surface
    ao_p99_abs: float | None = None

    def as_dict(self) -> dict:
        psm = None if self.psm is None else {k: v for k, v in self.psm.items() if k.split("_")[0] in ("cloud", "receivers", "all")}
        return {"psm": psm, "ao_mean_abs": self.ao_mean_abs, "ao_p99_abs": self.ao_p99_abs}


def psm_error(ctx, scene, settings: Settings) -> dict:
    """The PSM error row of ``settings`` (at its render.time), as ``psmlab accuracy`` makes it."""
    from app.shadows.accuracy import error_table

    return error_table(scene, [settings], ctx=ctx)[0]


def ao_error(renderer: Renderer) -> tuple[float, float]:
    """(mean, p99) of |AO - AO_ref| over the surface pixels of the renderer's last frame: its AO
    as rendered against the 256-sample reference at its radius and intensity."""
    from app.ssao.passes import SsaoPass
    from app.ssao.reference import ao_errors, read_ao, reference_ao, surface_mask

    frame, s = renderer.last_frame, renderer.settings
    ssao = SsaoPass(renderer.ctx, renderer.shaders)
    try:
        ref = reference_ao(ssao, frame, float(s["ssao.radius_px"]), intensity=float(s["ssao.intensity"]))
    finally:
        ssao.release()
    return ao_errors(read_ao(frame), ref, surface_mask(frame))


class Compare:
    """Two renderers, one scene state. ``a`` is the live side, ``b`` the one being tried."""

    def __init__(self, ctx, scene, a: Settings, b: Settings, debug: bool = False, a_renderer: Renderer | None = None):
        """``a_renderer``: an existing renderer to be side A (the window's); it stays its owner's."""
        self.ctx = ctx
        self.scene = scene
        self._owns_a = a_renderer is None
        self.a = a_renderer if a_renderer is not None else Renderer(ctx, scene, a, debug=debug)
        self.b = None
        self._errors: dict = {}  # (side settings key, camera key) -> SideErrors
        try:
            self.b = Renderer(ctx, scene, self.a.settings, debug=debug)
            self.b.camera = self.a.camera
            self.set_b(b)
        except BaseException:
            self.release()
            raise

    # -- inputs -----------------------------------------------------------------------------
    @property
    def camera(self):
        return self.a.camera

    @camera.setter
    def camera(self, camera):
        self.a.camera = self.b.camera = camera

    def set_scene(self, scene, reset_camera: bool = True):
        self.scene = scene
        if self._owns_a:  # a borrowed A is its owner's to switch
            self.a.set_scene(scene, reset_camera)
        self.b.set_scene(scene, reset_camera=False)
        self.b.camera = self.a.camera

    def a_memory_bytes(self) -> int:
        frame = self.a.last_frame
        if frame is not None and "psm.memory_bytes" in frame.stats:
            return int(frame.stats["psm.memory_bytes"])
        return planned_memory_bytes(self.a.settings, self.scene, self.a.resolution)

    def set_b(self, settings: Settings):
        """Take B's settings (a copy), or raise BudgetError and keep the old ones."""
        check_fits_beside(self.a_memory_bytes(), settings, self.a.settings["psm.memory_budget_mb"], self.scene,
                          self.b.resolution)
        self.b.settings = settings.copy()

    def swap(self):
        """A becomes B and B becomes A: the renderers trade places, so nothing is rebuilt. (A
        borrowed side A trades settings instead: its owner keeps its renderer.)"""
        if not self._owns_a:
            a_settings = self.a.settings
            self.a.settings = self.b.settings.copy()
            self.b.settings = a_settings.copy()
            return
        self.a, self.b = self.b, self.a

    def keep_b(self):
        """Copy B's settings into A ("keep this")."""
        self.a.settings = self.b.settings.copy()

    # -- the frame --------------------------------------------------------------------------
    def render(self, time: float | None = None):
        """Both sides at one time (A's render.time unless given): (frame_a, frame_b)."""
        t = float(self.a.settings["render.time"] if time is None else time)
        return self.a.render(t), self.render_b(t)

    def render_b(self, t: float):
        """B at time ``t`` through A's camera, at A's size and on A's clock (render.animate: a
        pause pauses both sides); the window renders A itself."""
        self.b.camera = self.a.camera
        self.b.settings = self._b_following_a(self.b.settings, t)
        return self.b.render(t)

    def _b_following_a(self, b_settings: Settings, t: float) -> Settings:
        a = self.a.settings
        want = {"render.time": t, "render.size": a["render.size"], "render.animate": a["render.animate"]}
        if any(b_settings[k] != v for k, v in want.items()):
            b_settings = b_settings.copy()
            b_settings.update(want)
        return b_settings

    def colors(self) -> tuple[np.ndarray, np.ndarray]:
        return self.a.read_color(), self.b.read_color()

    def diff(self) -> np.ndarray:
        return luminance_diff(*self.colors())

    def image(self, view: str = "split", divider: float = 0.5, scale: float = DEFAULT_DIFF_SCALE) -> np.ndarray:
        """(H, W, 3) uint8 of the last frames: split, diff, a or b."""
        a, b = self.colors()
        if view == "split":
            return split_image(a, b, divider)
        if view == "diff":
            return diff_image(luminance_diff(a, b), scale)
        if view in ("a", "b"):
            return (a if view == "a" else b)[..., :3].copy()
        raise GpuError(f"compare view {view!r} is not known: expected one of {', '.join(VIEWS)}")

    # -- numbers ----------------------------------------------------------------------------
    def freeze(self) -> FrozenState:
        """The state of this moment (A's time, both sides' settings, a copy of the camera), for
        errors computed over the next frames while the scene moves on."""
        a = self.a.settings.copy()
        return FrozenState(a, self._b_following_a(self.b.settings, float(a["render.time"])).copy(),
                           copy.deepcopy(self.a.camera))

    def _error_key(self, settings: Settings, camera) -> tuple:
        s = settings.as_dict()
        cam = camera.state(tuple(s["render.size"]))
        return (tuple(sorted((k, repr(v)) for k, v in s.items())), id(self.scene),
                cam.view.tobytes(), cam.proj.tobytes())

    def _sides(self, state: FrozenState):
        return (("a", self.a, state.a), ("b", self.b, state.b))

    def errors_cached(self, state: FrozenState | None = None) -> bool:
        state = state or self.freeze()
        return all(self._error_key(s, state.camera) in self._errors for _, _, s in self._sides(state))

    def error_steps(self, state: FrozenState | None = None):
        """Compute both sides' errors for ``state`` (this moment's when None) one step at a time
        (the window draws a frame between steps): yields (steps done, steps in all). The AO step
        renders the side at the frozen settings and camera, then gives it back its own. Steps
        already in the cache cost nothing."""
        state = state or self.freeze()
        sides = {name: (r, s) for name, r, s in self._sides(state)}
        for i, name in enumerate(ERROR_STEPS):
            side, what = name.split(".")
            r, s = sides[side]
            errs = self._errors.setdefault(self._error_key(s, state.camera), SideErrors())
            if what == "psm" and errs.psm is None:
                errs.psm = psm_error(self.ctx, self.scene, s)
            elif what == "ao" and errs.ao_mean_abs is None:
                errs.ao_mean_abs, errs.ao_p99_abs = self._ao_error_at(r, s, state.camera)
            yield i + 1, len(ERROR_STEPS)
        if len(self._errors) > 64:  # an edited B leaves old keys behind: keep the two in use
            keep = {self._error_key(s, state.camera) for _, _, s in self._sides(state)}
            self._errors = {k: v for k, v in self._errors.items() if k in keep}

    @staticmethod
    def _ao_error_at(r: Renderer, settings: Settings, camera) -> tuple[float, float]:
        own = (r.settings, r.camera)
        try:
            r.settings, r.camera = settings, camera
            r.render()
            return ao_error(r)
        finally:
            r.settings, r.camera = own

    def errors(self, state: FrozenState | None = None) -> dict:
        """{'a': SideErrors, 'b': SideErrors} for ``state`` (now when None), computed where not cached."""
        state = state or self.freeze()
        for _ in self.error_steps(state):
            pass
        return self.cached_errors(state)

    def cached_errors(self, state: FrozenState | None = None) -> dict:
        """What is in the cache for ``state`` (now when None), each side (None where not)."""
        state = state or self.freeze()
        return {name: self._errors.get(self._error_key(s, state.camera)) for name, _, s in self._sides(state)}

    def memory(self) -> dict:
        """Particle-shadow GPU memory of each side, bytes, from the last frames."""
        out = {}
        for name, r in (("a", self.a), ("b", self.b)):
            frame = r.last_frame
            out[name] = int(frame.stats.get("psm.memory_bytes", 0)) if frame is not None else None
        return out

    def timings(self) -> dict:
        return {"a": self.a.timings(), "b": self.b.timings()}

    def report(self, with_errors: bool = True) -> dict:
        out = {"settings": {}, "changed": sorted(self.a.settings.diff(self.b.settings)),
               "gpu_ms_mean": {}, "psm_memory_bytes": self.memory()}
        for name, r in (("a", self.a), ("b", self.b)):
            out["settings"][name] = r.settings.as_dict()  # tuples (sizes, vectors) print as JSON lists
            out["gpu_ms_mean"][name] = {row["pass"]: row["mean"] for row in r.timings()}
        d = self.diff()
        out["difference"] = {"max_abs": float(np.abs(d).max()) if d.size else 0.0,
                             "mean_abs": float(np.abs(d).mean()) if d.size else 0.0,
                             "pixels_changed": int(np.count_nonzero(d))}
        if with_errors:
            out["errors"] = {k: v.as_dict() for k, v in self.errors().items()}
        return out

    def release(self):
        for r, owned in ((self.a, self._owns_a), (self.b, True)):
            if r is not None and owned:
                r.release()
