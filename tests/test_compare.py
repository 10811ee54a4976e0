"""Issue 17, headless: A/B compare (app/compare.py) and `psmlab compare`.

Expected values come from elsewhere: separate plain renders (psm.mode=off for "no particle
shadow"), the exact float64 transmittance at the G-buffer's world positions, and the tables
`psmlab accuracy` prints."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from app.compare import BudgetError, Compare, diff_image, luminance_diff, split_image
from app.reference.transmittance import reference_transmittance
from app.renderer import Renderer
from app.scene import light_direction, particles_at
from app.ssao.reference import texture_to_array
from tests.conftest import small_settings
from tests.gl_objects import GlObjectCounter
from tests.test_reliability import assert_refused, psmlab

SMALL = ["--size", "192x108"]
SMALL_A = ["--a-set", "particles.count=2048", "--a-set", "render.shadow_map_size=512", "--a-set", "ssao.blur=false"]


@pytest.fixture
def make_compare(ctx):
    made = []

    def make(scene, a, b):
        c = Compare(ctx, scene, a, b, debug=True)
        made.append(c)
        return c

    yield make
    for c in made:
        c.release()


def plain_color(ctx, scene, settings) -> np.ndarray:
    r = Renderer(ctx, scene, settings)
    try:
        r.render()
        return r.read_color()
    finally:
        r.release()


def test_identical_sides_differ_by_exactly_zero(default_scene, make_compare):
    s = small_settings(default_scene, **{"render.time": 1.5})
    c = make_compare(default_scene, s, s)
    c.render()
    a, b = c.colors()
    assert np.array_equal(a, b)
    d = c.diff()
    assert d.shape == (108, 192) and np.count_nonzero(d) == 0
    assert np.all(c.image("diff") == 255)  # zero is the white middle of the diverging scale
    assert c.report(with_errors=False)["difference"] == {"max_abs": 0.0, "mean_abs": 0.0, "pixels_changed": 0}


def test_both_sides_share_time_camera_and_particles(default_scene, make_compare):
    a = small_settings(default_scene, **{"render.time": 2.0})
    b = small_settings(default_scene, **{"render.time": 7.0, "ssao.interleave": 2})
    c = make_compare(default_scene, a, b)
    c.camera.yaw_deg += 25.0  # one camera object: B sees the orbit too
    fa, fb = c.render()
    assert fa.time == fb.time == 2.0
    assert np.array_equal(fa.camera.view, fb.camera.view)
    assert np.array_equal(fa.particles.position, fb.particles.position)
    assert c.a.passes[0] is not c.b.passes[0]  # each side its own GPU resources


def test_psm_256_to_64_differs_where_particles_shadow_and_not_on_open_ground(ctx, default_scene, make_compare):
    a = small_settings(default_scene, **{"psm.resolution": 256, "psm.depth": 64, "ssao.enabled": False})
    b = a.copy()
    b.set("psm.resolution", 64)
    c = make_compare(default_scene, a, b)
    c.render()
    d = c.diff()
    # Where the particle shadow touches the image at all: A against the same frame without it.
    off = a.copy()
    off.set("psm.mode", "off")
    img_a = c.a.read_color()[..., :3].astype(int)
    shadowed = np.abs(img_a - plain_color(ctx, default_scene, off)[..., :3]).max(axis=2) > 0
    # Open ground: a surface whose exact transmittance is 1 (no particle disc on its light ray),
    # several pixels away from any pixel the shadow or a particle touches.
    pos = texture_to_array(c.a.last_frame["gbuffer.position"])[..., :3].reshape(-1, 3)
    depth = texture_to_array(c.a.last_frame["gbuffer.linear_depth"]).reshape(-1)
    p = particles_at(default_scene, a)
    t_ref = reference_transmittance(p.position, p.radius, p.alpha, light_direction(default_scene, a), pos).reshape(d.shape)
    near = shadowed.copy()
    for dy in range(-6, 7):
        for dx in range(-6, 7):
            near |= np.roll(np.roll(shadowed, dy, 0), dx, 1)
    open_ground = (t_ref == 1.0) & (depth.reshape(d.shape) > 0) & ~near
    assert open_ground.sum() > 0.2 * d.size
    assert np.count_nonzero(d[open_ground]) == 0
    assert np.count_nonzero(d[shadowed]) > 0.05 * shadowed.sum()


def test_split_and_diff_images():
    a = np.zeros((4, 10, 4), np.uint8)
    b = np.full((4, 10, 4), 90, np.uint8)
    s = split_image(a, b, 0.5)
    assert (s[:, :4] == 0).all() and (s[:, 4] == 255).all() and (s[:, 5:] == 90).all()
    d = luminance_diff(a, b)
    assert (d == 90).all() and (luminance_diff(b, a) == -90).all()
    red, blue = diff_image(d, 90.0)[0, 0], diff_image(-d, 90.0)[0, 0]
    # colormap.glsl's ends: red (0.9, 0.1, 0.05), blue (0.1, 0.3, 0.95), in 8 bits
    assert np.abs(red - np.array([0.9, 0.1, 0.05]) * 255).max() <= 0.5 + 1e-9
    assert np.abs(blue - np.array([0.1, 0.3, 0.95]) * 255).max() <= 0.5 + 1e-9


def test_swap_and_keep(default_scene, make_compare):
    a = small_settings(default_scene)
    b = small_settings(default_scene, **{"ssao.interleave": 2})
    c = make_compare(default_scene, a, b)
    ra, rb = c.a, c.b
    c.swap()
    assert c.a is rb and c.b is ra and c.a.settings["ssao.interleave"] == 2
    c.keep_b()
    assert c.a.settings == c.b.settings and c.a.settings["ssao.interleave"] == 4


def test_b_over_the_budget_beside_a_is_refused_and_kept(default_scene, make_compare):
    a = small_settings(default_scene, **{"psm.resolution": 128, "psm.depth": 128, "psm.memory_budget_mb": 24,
                                         "psm.voxelize": "compute"})
    c = make_compare(default_scene, a, a)  # 2 x 10.3 MiB: fits
    c.render()
    big = a.copy()
    big.update({"psm.resolution": 256, "psm.depth": 128})
    with pytest.raises(BudgetError, match=r"B does not fit the memory budget beside A.*psm.memory_budget_mb=24"):
        c.set_b(big)
    assert c.b.settings["psm.resolution"] == 128


def _accuracy_row(out: str, first_cells: str) -> list[float]:
    line = next(l for l in out.splitlines() if l.startswith(first_cells))
    return [float(x) for x in re.findall(r"\d+\.\d+", line[len(first_cells):])]


def _ok(result) -> str:
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    return result.stdout


# The command-line runs are subprocesses (tests/test_reliability.py's psmlab): a command makes and
# releases its own GL context, which would leave this session's context not current.
def test_json_errors_agree_with_psmlab_accuracy():
    common = ["--size", "192x108", "--set", "particles.count=2048", "--set", "ssao.blur=false",
              "--set", "render.shadow_map_size=512"]
    # the voxelization psmlab accuracy tabulates first (whatever auto takes on this GPU)
    report = json.loads(_ok(psmlab("compare", *SMALL, *SMALL_A, "--a-set", "psm.voxelize=compute", "--b-set",
                                   "psm.voxelize=compute", "--a-set", "psm.resolution=128", "--a-set",
                                   "psm.depth=128", "--b-set", "psm.resolution=64", "--b-set", "psm.depth=64",
                                   "--a-set", "ssao.radius_px=16", "--a-set", "ssao.interleave=1",
                                   "--b-set", "ssao.interleave=2", "--json", timeout=300)))
    psm = _ok(psmlab("accuracy", "--suite", "psm", *common, timeout=300))
    ssao = _ok(psmlab("accuracy", "--suite", "ssao", *common, timeout=300))
    for side, n in (("a", 128), ("b", 64)):
        e = report["errors"][side]["psm"]
        cloud_rmse, _, _, recv_rmse, _, _ = _accuracy_row(psm, f"| {n}²x{n} | rgba8 |")
        assert round(e["cloud_rmse"], 4) == pytest.approx(cloud_rmse, abs=1e-12)
        assert round(e["receivers_rmse"], 4) == pytest.approx(recv_rmse, abs=1e-12)
    cells = _accuracy_row(ssao, "| 16 |")  # full-res mean/p99/occluded, 2x2 ..., 4x4 ...
    assert round(report["errors"]["a"]["ao_mean_abs"], 4) == pytest.approx(cells[0], abs=1e-12)
    assert round(report["errors"]["b"]["ao_mean_abs"], 4) == pytest.approx(cells[3], abs=1e-12)


def test_cli_writes_split_and_diff_pngs(tmp_path, ctx, default_scene):
    from PIL import Image

    from app.settings import layered_settings

    images = {}
    for view in ("split", "diff"):
        out = tmp_path / f"{view}.png"
        assert _ok(psmlab("compare", *SMALL, *SMALL_A, "--b-set", "psm.resolution=64", "--view", view,
                          "--out", out)) == ""
        images[view] = np.asarray(Image.open(out)).astype(np.int32)
        assert images[view].shape == (108, 192, 3)
    # What the two sides are on their own: plain renders of A's settings and of B's (A's, then
    # psm.resolution=64), the same scene, size and time.
    a_set = [SMALL_A[i + 1] for i in range(0, len(SMALL_A), 2)]
    a = layered_settings(default_scene.settings, assignments=a_set, size="192x108")
    b = layered_settings(a.as_dict(), assignments=["psm.resolution=64"], size="192x108")
    ca, cb = (plain_color(ctx, default_scene, s)[..., :3].astype(np.int32) for s in (a, b))
    assert np.abs(ca - cb).max() >= 3, "the two PSM resolutions must differ somewhere for this test to mean anything"
    # Each side named: white text on a black box ('A' top left, 'B' top right, 'B - A' on the
    # difference); everywhere else the images as rendered.
    from app.compare import label_boxes

    masks = {}
    for view in ("split", "diff"):
        boxes = label_boxes(view, (192, 108), 0.5)
        assert [t for t, _ in boxes] == (["A", "B"] if view == "split" else ["B - A"])
        masks[view] = np.zeros((108, 192), bool)
        for _, (x, y, w, h) in boxes:
            box = images[view][y:y + h, x:x + w]
            assert (box.max(axis=2) == 0).mean() > 0.5 and (box.min(axis=2) > 200).sum() >= 8
            masks[view][y:y + h, x:x + w] = True
    split, keep = images["split"], ~masks["split"]
    assert np.array_equal(split[:, :95][keep[:, :95]], ca[:, :95][keep[:, :95]])
    assert np.array_equal(split[:, 96:][keep[:, 96:]], cb[:, 96:][keep[:, 96:]])
    assert (split[:, 95] == 255).all()  # the divider line at half the width
    diff = images["diff"].copy()
    diff[masks["diff"]] = 255  # under the label: compared as if equal (skipped below)
    lum = np.where(masks["diff"], 0, (cb.sum(axis=-1) - ca.sum(axis=-1)) / 3.0)
    assert (diff[lum == 0] == 255).all()  # equal pixels are white on the diverging scale
    darker, lighter = lum <= -1, lum >= 1
    assert darker.any() or lighter.any()
    assert (diff[darker][:, 2] > diff[darker][:, 0]).all()  # B darker: towards blue
    assert (diff[lighter][:, 0] > diff[lighter][:, 2]).all()  # B lighter: towards red


@pytest.mark.parametrize("args, words", [
    (["--b-set", "psm.bogus=1", "--json"], ["side B", "--b-set", "unknown setting 'psm.bogus'"]),
    (["--a-set", "psm.resolution=100", "--json"], ["side A", "'psm.resolution'", "100"]),
    (["--b-preset", "nope.toml", "--json"], ["side B", "nope.toml", "no such preset"]),
    (["--view", "flicker", "--out", "x.png"], ["--view 'flicker'", "split, diff"]),
    (["--out", "x.jpg"], ["--out x.jpg", ".png"]),
    (["--view", "diff", "--scale", "inf", "--out", "x.png"], ["--scale inf", "positive, finite"]),  # was accepted
    (["--view", "diff", "--scale", "nan", "--out", "x.png"], ["--scale nan", "positive, finite"]),
    (["--divider", "inf", "--out", "x.png"], ["--divider inf", "[0, 1]"]),
    (["--divider", "nan", "--out", "x.png"], ["--divider nan", "[0, 1]"]),
    # a refusal of the GPU as B renders said nothing of the side
    (["--b-set", "particles.count=16000000", "--json", "--no-errors"],
     ["side B (--b-set / --b-preset): particles.count=16000000", "largest storage block"]),
    ([], ["nothing to write"]),
    (["--a-set", "psm.memory_budget_mb=100", "--a-set", "psm.resolution=256", "--a-set", "psm.voxelize=compute",
      "--b-set", "psm.voxelize=compute", "--json"],
     ["B does not fit the memory budget beside A", "psm.memory_budget_mb=100"]),
])
def test_bad_input_is_refused_with_exit_2(args, words):
    assert_refused(psmlab("compare", *SMALL, *SMALL_A, *args), *words)


def test_gl_objects_stay_flat_when_b_is_edited_1000_times(ctx, default_scene, make_compare):
    a = small_settings(default_scene, **{"render.size": (48, 27), "psm.resolution": 32, "psm.depth": 32,
                                         "particles.count": 256})
    c = make_compare(default_scene, a, a)
    counter = GlObjectCounter(ctx)
    edits = [("psm.resolution", (32, 64)), ("ssao.interleave", (1, 2, 4)), ("psm.format", ("rgba8", "optical_depth")),
             ("psm.mode", ("psm", "external", "off")), ("ssao.radius_px", (8.0, 16.0))]
    b = a.copy()
    for i in range(1000):
        key, values = edits[i % len(edits)]
        b = b.copy()
        b.set(key, values[(i // len(edits)) % len(values)])
        c.set_b(b)
        c.render()
        if i == 99:
            ctx.finish()
            before = counter.counts()
    ctx.finish()
    assert counter.counts() == before


def test_b_starts_from_a_unless_from_defaults():
    args = ("compare", *SMALL, *SMALL_A, "--a-set", "ssao.interleave=2", "--b-set", "psm.resolution=64",
            "--json", "--no-errors")
    over_a = json.loads(_ok(psmlab(*args)))
    assert over_a["changed"] == ["psm.resolution"] and over_a["settings"]["b"]["ssao.interleave"] == 2
    assert "errors" not in over_a
    from_defaults = json.loads(_ok(psmlab(*args, "--b-from-defaults")))
    assert from_defaults["settings"]["b"]["ssao.interleave"] == 4  # the schema's default
    assert {"ssao.interleave", "psm.resolution", "particles.count"} <= set(from_defaults["changed"])
    assert from_defaults["settings"]["a"]["render.size"] == from_defaults["settings"]["b"]["render.size"] == [192, 108]
