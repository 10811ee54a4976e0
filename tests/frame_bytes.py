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


def _frames(ctx, scene, settings, frames: int, before_each=None):
    """(n, renderer, frame, views) for each of ``frames`` frames of one renderer,
    ``before_each(renderer)`` run before each; ``views()`` renders every debug view of the frame
    and returns {name: its image}; everything is released at the end."""
    renderer = Renderer(ctx, scene, settings, debug=True)
    views = [DebugView(ctx, renderer.shaders, spec) for spec in VIEWS]
    try:
        for n in range(frames):
            if before_each is not None:
                before_each(renderer)
            frame = renderer.render()
            yield n, renderer, frame, lambda: {view.spec.name: view.render(frame) for view in views}
    finally:
        for view in views:
            view.release()
        renderer.release()


def _resource_bytes(n: int, frame, seen: dict) -> None:
    """Each readable frame resource; the particle buffer only when it holds a record (at
    particles.count = 0 nothing writes or reads it)."""
    for name, obj in frame.resources.items():
        if isinstance(obj, READABLE) and not (name == "particles.buffer" and frame.particles.count == 0):
            seen[f"frame {n}: {name}"] = obj.read()


def frame_bytes(ctx, scene, variant: str, inspect=None) -> dict:
    seen = {}
    settings = small_settings(scene, **{**TINY, **VARIANTS[variant]})
    for n, renderer, frame, views in _frames(ctx, scene, settings, 2):
        seen[f"frame {n}: image"] = renderer.read_color().tobytes()
        _resource_bytes(n, frame, seen)
        seen.update({f"frame {n}: debug view {name}": image.read() for name, image in views().items() if image is not None})
        if n == 1 and inspect is not None:
            inspect(renderer.shaders)  # the ShaderLibrary, every program of the frames built
    return seen


def differences(a: dict, b: dict) -> list:
    assert a.keys() == b.keys()
    assert len(a) > 4  # the image, resources and views were read
    return [k for k in a if a[k] != b[k]]


def random_frames(ctx, scene, seed: int, frames: int = 15):
    """Frames of a random walk through the whole settings schema (test_soak.py's values, three
    changed before each frame), yielded as they are rendered, every debug view drawn."""
    rng = np.random.default_rng(seed)
    for _, _, frame, views in _frames(ctx, scene, small_settings(scene, **TINY), frames,
                                      lambda renderer: flip_settings(renderer, rng, 3)):
        views()
        yield frame


def random_walk_bytes(ctx, scene, seed: int, frames: int = 10) -> dict:
    """frame_bytes for the frames of random_frames: each frame's image and readable resources."""
    seen = {}
    for n, frame in enumerate(random_frames(ctx, scene, seed, frames)):
        seen[f"frame {n}: image"] = frame["color"].read()
        _resource_bytes(n, frame, seen)
    return seen
