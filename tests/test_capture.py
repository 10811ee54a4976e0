"""Headless captures of the default scene: reference image, content, GL errors, the CLI."""
import json
import subprocess
import sys

import numpy as np
import pytest

from app import ROOT, math3d
from app.capture import render_headless, to_json
from tests.conftest import small_settings


def pixel_of(frame, world):
    """Screen pixel (x, y from the top) of a world point in a frame."""
    ndc = math3d.transform_points(np.array([world], np.float64), frame.camera.view_proj)[0]
    w, h = frame.size
    return int((ndc[0] * 0.5 + 0.5) * w), int((0.5 - ndc[1] * 0.5) * h)


def luminance(img, xy, r=2):
    x, y = xy
    patch = img[max(y - r, 0):y + r + 1, max(x - r, 0):x + r + 1, :3].astype(np.float64)
    return float(patch.mean())


@pytest.fixture(scope="module")
def default_capture(gl_session, default_scene):
    s = small_settings(default_scene, **{"render.size": (320, 180)})
    renderer, frame = render_headless(gl_session, default_scene, s, debug=True)
    img = renderer.read_color()
    yield renderer, frame, img
    renderer.release()


def test_default_capture_matches_reference(default_capture, compare_image, ctx):
    _, _, img = default_capture
    compare_image("default_320x180", img, tol=3.0)


def test_ground_under_a_box_is_darker_than_open_ground(default_capture, default_scene):
    _, frame, img = default_capture
    box = default_scene.boxes[0]
    top = np.array(box.center) + np.array([0, box.size[1] / 2, 0])
    d = frame.light_dir
    in_shadow = top + d * (top[1] / -d[1])  # where the ray through the box's top centre meets the ground
    lit = luminance(img, pixel_of(frame, (-1.5, 0.0, 5.0)))
    shadowed = luminance(img, pixel_of(frame, in_shadow))
    assert shadowed < 0.75 * lit, (shadowed, lit)


def test_particles_are_visible_against_the_sky(gl_session):
    """Look up at the plume from below its centre: sky behind it, particles must show."""
    import tomllib

    from app import DEFAULT_SCENE
    from app.scene import scene_from_dict

    data = tomllib.loads(DEFAULT_SCENE.read_text())
    data["camera"].update({"target": data["emitters"][0]["center"], "pitch": -8.0, "distance": 12.0})
    scene = scene_from_dict(data, "default, looking up")
    imgs = {}
    for count in (2048, 0):
        s = small_settings(scene, **{"render.size": (160, 90), "particles.count": count})
        r, f = render_headless(gl_session, scene, s)
        imgs[count] = r.read_color().astype(np.int16)
        passes = f.stats["passes_run"]
        r.release()
    assert "particles" not in passes  # a pass the scene does not need is not run
    x, y = 80, 45
    sky = imgs[0][y - 8:y + 9, x - 8:x + 9, :3]
    assert sky[..., 2].mean() > sky[..., 0].mean() + 20  # it is sky behind the plume's centre
    change = np.abs(imgs[2048][y - 8:y + 9, x - 8:x + 9, :3] - sky).mean()
    assert change > 20, change


def test_capture_is_reproducible_bit_for_bit(gl_session, default_scene):
    s = small_settings(default_scene, **{"render.size": (96, 54), "render.time": 3.5})
    imgs = []
    for _ in range(2):
        r, _ = render_headless(gl_session, default_scene, s)
        imgs.append(r.read_color())
        r.release()
    assert np.array_equal(imgs[0], imgs[1])


def run_cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "app", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, **kw)


def test_cli_capture_writes_png_and_json(tmp_path, ctx, default_scene):
    out = tmp_path / "c.png"
    p = run_cli("capture", "--size", "64x36", "--set", "psm.resolution=64", "--set", "psm.depth=64",
                "--set", "render.shadow_map_size=512", "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    assert report["settings"]["render.size"] == [64, 36]
    assert "geometry" in report["gpu_ms"] and "composite" in report["passes_run"]
    from PIL import Image

    from app.settings import layered_settings

    png = np.asarray(Image.open(out))
    assert png.shape == (36, 64, 3)
    # The same settings rendered here: the PNG holds that frame's pixels, top row first.
    s = layered_settings(default_scene.settings, size="64x36", assignments=[
        "psm.resolution=64", "psm.depth=64", "render.shadow_map_size=512"])
    renderer, _ = render_headless(ctx, default_scene, s)
    try:
        assert np.array_equal(png, renderer.read_color()[..., :3])
    finally:
        renderer.release()


def test_capture_report_lists_the_talks_8_bit_loss_as_a_warning(gl_session, default_scene, tmp_path):
    """Issue 36: capture --json's report names the raster RGBA8 PSM's loss of faint particles
    (app/shadows/psm/loss.py) under "warnings", and nothing where nothing is lost."""
    from app.capture import capture

    faint = small_settings(default_scene, **{"psm.voxelize": "raster", "particles.alpha": 0.001})
    report = capture(gl_session, default_scene, faint, str(tmp_path / "f.png"), with_report=True)
    assert len(report["warnings"]) == 1 and "psm.voxelize=compute" in report["warnings"][0]
    assert report["stats"]["psm.precision_loss"] == report["warnings"][0]
    json.loads(to_json(report))  # the report stays JSON
    plain = capture(gl_session, default_scene, small_settings(default_scene), str(tmp_path / "p.png"), with_report=True)
    assert plain["warnings"] == [] and "psm.precision_loss" not in plain["stats"]


@pytest.mark.parametrize("args, words", [
    (["capture", "--set", "psm.resolution=100", "--out", "x.png"], ["psm.resolution", "100", "64 | 128"]),
    (["capture", "--set", "bogus.key=1", "--out", "x.png"], ["unknown setting", "bogus.key"]),
    (["capture", "--scene", "no/such.toml", "--out", "x.png"], ["no/such.toml", "no such scene file"]),
    (["capture", "--size", "10x0", "--out", "x.png"], ["render.size"]),
    (["capture", "--view", "nope", "--size", "8x8", "--out", "x.png"], ["--view", "nope"]),
    (["capture"], ["--out"]),
    # issue 36: each allowed, not together (a coverage tile is at least one PSM texel)
    (["capture", "--set", "psm.coverage_tiles=64", "--set", "psm.resolution=32", "--out", "x.png"],
     ["psm.coverage_tiles", "psm.resolution", "at most"]),
    (["capture", "--set", "light.direction=1e-30,-1e-30,0", "--out", "x.png"],
     ["light.direction", "squared length of at least 1e-12"]),
])
def test_cli_refuses_bad_input_with_exit_2_and_no_traceback(args, words, tmp_path):
    p = run_cli(*args)
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    for w in words:
        assert w in p.stderr


def test_an_out_of_another_format_is_refused_before_any_render(monkeypatch, capsys):
    from app.cli import main
    from app.gpu import context

    def no_gpu():
        raise AssertionError("the name was refused only after a GL context was made")

    monkeypatch.setattr(context, "create_headless_context", no_gpu)
    assert main(["capture", "--size", "8x8", "--out", "shot.jpg"]) == 2
    err = capsys.readouterr().err
    assert "--out shot.jpg: expected a .png or .npy file name" in err and "Traceback" not in err
