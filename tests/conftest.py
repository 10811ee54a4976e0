"""Shared test fixtures: one EGL context for the whole session (moderngl's own test habit),
a GL-error check around each test that uses it, and image comparison with reference PNGs.

Regenerate reference images with ``pytest --regen-images``; a failed comparison writes the
actual image and a diff next to each other under tests/_out/.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from app import DEFAULT_SCENE

IMAGES = Path(__file__).parent / "images"
OUT = Path(__file__).parent / "_out"


def pytest_addoption(parser):
    parser.addoption("--regen-images", action="store_true", help="rewrite tests/images/*.png from this run")


@pytest.fixture(scope="session", autouse=True)
def _no_user_profiles(tmp_path_factory):
    """The user's own device profiles (``$XDG_CONFIG_HOME/psmlab/profiles``) never reach a test:
    ``auto`` resolves from the profiles psmlab ships, as on a fresh machine (app/profile.py)."""
    from app.profile import forget_cached

    os.environ["XDG_CONFIG_HOME"] = str(tmp_path_factory.mktemp("xdg-config"))
    forget_cached()
    yield


@pytest.fixture(scope="session")
def gl_session():
    from app.gpu.context import create_headless_context

    ctx = create_headless_context()
    yield ctx
    ctx.release()


@pytest.fixture
def ctx(gl_session):
    assert gl_session.error == "GL_NO_ERROR"
    yield gl_session
    err = gl_session.error
    # moderngl re-binds the last framebuffer it used when it makes a new one, even a released
    # one: leave framebuffer 0 bound so the next test starts clean.
    gl_session.detect_framebuffer(0).use()
    assert err == "GL_NO_ERROR", f"GL error left by the test: {err}"


@pytest.fixture(scope="session")
def default_scene():
    from app.scene import load_scene

    return load_scene(DEFAULT_SCENE)


def small_settings(scene, **overrides):
    """Settings for fast llvmpipe renders: small image, small PSM, few particles."""
    from app.scene import scene_settings

    s = scene_settings(scene)
    s.update({"render.size": (192, 108), "render.shadow_map_size": 512, "psm.resolution": 64, "psm.depth": 64,
              "particles.count": 2048})
    s.update(overrides)
    return s


@pytest.fixture
def make_renderer(ctx):
    made = []

    def make(scene, settings, **kw):
        from app.renderer import Renderer

        r = Renderer(ctx, scene, settings, debug=True, **kw)
        made.append(r)
        return r

    yield make
    for r in made:
        r.release()


@pytest.fixture
def compare_image(request):
    """compare_image(name, img_uint8_hw3or4, tol=mean abs tolerance in 0..255, max_bad=fraction)."""
    regen = request.config.getoption("--regen-images")

    def compare(name: str, img: np.ndarray, tol: float = 2.0, pixel_tol: int = 24, max_bad: float = 0.01):
        from PIL import Image

        path = IMAGES / f"{name}.png"
        img = np.ascontiguousarray(img[..., :3])
        if regen or not path.exists():
            IMAGES.mkdir(exist_ok=True)
            Image.fromarray(img).save(path)
            if not regen:
                pytest.fail(f"no reference image {path}; wrote one from this run: check it and commit it")
            return
        ref = np.asarray(Image.open(path).convert("RGB"))
        assert ref.shape == img.shape, f"{name}: size {img.shape} differs from reference {ref.shape}"
        diff = np.abs(ref.astype(np.int16) - img.astype(np.int16))
        mean = float(diff.mean())
        bad = float((diff.max(axis=2) > pixel_tol).mean())
        if mean > tol or bad > max_bad:
            OUT.mkdir(exist_ok=True)
            Image.fromarray(img).save(OUT / f"{name}.actual.png")
            Image.fromarray(np.clip(diff * 4, 0, 255).astype(np.uint8)).save(OUT / f"{name}.diff.png")
            pytest.fail(f"{name}: mean abs diff {mean:.2f} (tol {tol}), {bad:.2%} pixels off by > {pixel_tol} "
                        f"(tol {max_bad:.2%}); see tests/_out/{name}.*.png")

    return compare
