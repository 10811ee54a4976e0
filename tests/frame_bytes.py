"""Every byte a frame variant shows: the image, each readable frame resource and each debug view,
two frames in a row, for tests that render a variant of test_frame_hazards.py under a changed GL
(poisoned memory, mirrored invocation order) and compare with an unchanged run."""
from __future__ import annotations

import moderngl
import numpy as np

from app.renderer import Renderer
from app.ui.debug_views import VIEWS, DebugView
from conftest import small_settings
from test_frame_hazards import TINY, VARIANTS
from test_soak import flip_settings

READABLE = (moderngl.Texture, moderngl.TextureArray, moderngl.Texture3D, moderngl.Buffer)
# Resources a variant leaves unwritten on purpose, and why nothing reads them there.
UNWRITTEN = {("no particles", "particles.buffer"): "particles.count = 0: no record is written or read"}


def frame_bytes(ctx, scene, variant: str, inspect=None) -> dict:
    renderer = Renderer(ctx, scene, small_settings(scene, **{**TINY, **VARIANTS[variant]}), debug=True)
    views = [DebugView(ctx, renderer.shaders, spec) for spec in VIEWS]
    seen = {}
    try:
        for n in range(2):
            frame = renderer.render()
            seen[f"frame {n}: image"] = renderer.read_color().tobytes()
            for name, obj in frame.resources.items():
                if isinstance(obj, READABLE) and (variant, name) not in UNWRITTEN:
                    seen[f"frame {n}: {name}"] = obj.read()
            for view in views:
                image = view.render(frame)
                if image is not None:
                    seen[f"frame {n}: debug view {view.spec.name}"] = image.read()
        if inspect is not None:
            inspect(renderer.shaders)  # the ShaderLibrary, every program of the frames built
    finally:
        for view in views:
            view.release()
        renderer.release()
    return seen


def differences(a: dict, b: dict) -> list:
    assert a.keys() == b.keys()
    assert len(a) > 4  # the image, resources and views were read
    return [k for k in a if a[k] != b[k]]


def random_frames(ctx, scene, seed: int, frames: int = 15):
    """Frames of a random walk through the whole settings schema (test_soak.py's values, three
    changed before each frame), yielded as they are rendered, every debug view drawn."""
    rng = np.random.default_rng(seed)
    renderer = Renderer(ctx, scene, small_settings(scene, **TINY), debug=True)
    views = [DebugView(ctx, renderer.shaders, spec) for spec in VIEWS]
    try:
        for _ in range(frames):
            flip_settings(renderer, rng, 3)
            frame = renderer.render()
            for view in views:
                view.render(frame)
            yield frame
    finally:
        for view in views:
            view.release()
        renderer.release()


def random_walk_bytes(ctx, scene, seed: int, frames: int = 10) -> dict:
    """frame_bytes for the frames of random_frames: each frame's image and readable resources."""
    seen = {}
    for n, frame in enumerate(random_frames(ctx, scene, seed, frames)):
        seen[f"frame {n}: image"] = frame["color"].read()
        for name, obj in frame.resources.items():
            if isinstance(obj, READABLE) and not (name == "particles.buffer" and frame.particles.count == 0):
                seen[f"frame {n}: {name}"] = obj.read()
    return seen
