"""Issue 17 in the window (Xvfb): compare mode's viewport, and a scripted session
(tests/ui/compare_session.py) through hot reload, resize, a scene switch, swap/keep and 1,000
edits of B with the GL object count flat."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from app import ROOT
from tests.ui.test_window import H, W, display, load, panel_columns, run_app  # noqa: F401 (display: a fixture)

pytestmark = pytest.mark.window
EDITS = 1000


def test_identical_sides_show_a_white_difference_and_a_changed_b_does_not(display, tmp_path):
    same, changed = tmp_path / "same.png", tmp_path / "changed.png"
    proc = run_app(display, same, "--compare-view", "diff")
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    proc = run_app(display, changed, "--compare-set", "psm.mode=off", "--compare-view", "diff")
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    # The viewport right of the panel, above the 'B - A' label in its bottom-left corner.
    view = (slice(0, H - 30), slice(panel_columns() + 8, W))
    assert (load(same)[view] == 255).all()  # zero difference: the scale's white middle everywhere
    blue = load(changed)[view]
    # No particle shadow in B: B is lighter where A is shadowed -> red on the diverging scale.
    reddish = (blue[..., 0] > blue[..., 2] + 30)
    assert reddish.mean() > 0.01


def test_bad_compare_set_is_refused_before_the_window_opens(display, tmp_path):
    proc = run_app(display, tmp_path / "x.png", "--compare-set", "psm.bogus=1")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "--compare-set (side B)" in proc.stderr and "psm.bogus" in proc.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.fixture(scope="module")
def session(display, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "session.json"
    env = {**os.environ, "DISPLAY": display, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "tests.ui.compare_session", str(out), str(EDITS)], env=env,
                          cwd=ROOT, capture_output=True, text=True, timeout=480)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(out.read_text())


def _one_scene_state(state, size):
    assert state["a_size"] == state["b_size"] == list(size)
    assert state["diff_shape"] == [size[1], size[0]]
    assert state["same_time"] and state["same_view"] and state["same_particles"]
    assert state["errors"] == []


def test_compare_mode_starts_with_both_sides_on_one_scene_state(session):
    _one_scene_state(session["start"], (320, 200))
    assert session["start"]["diff_nonzero"] > 0  # B has psm.resolution=32


def test_errors_are_computed_in_the_window_with_progress(session):
    assert session["error_progress"] == [[0, 4], [1, 4], [2, 4], [3, 4], [4, 4]]
    assert session["errors_current"]  # animation is off: nothing changed since
    a, b = session["errors"]["a"], session["errors"]["b"]
    assert 0 <= a["psm"]["receivers_rmse"] < b["psm"]["receivers_rmse"]  # B's PSM is 32 texels wide, A's 64
    assert a["ao_mean_abs"] == pytest.approx(b["ao_mean_abs"])  # the same SSAO settings


def test_compare_mode_survives_hot_reload(session):
    for before, after in session["reload_generations"]:  # A's and B's programs were all rebuilt
        assert after > before
    _one_scene_state(session["reload"], (320, 200))
    assert session["reload"]["diff_nonzero"] == session["start"]["diff_nonzero"]


def test_compare_mode_survives_resize(session):
    assert session["buffer_size"] == [400, 240]
    _one_scene_state(session["resize"], (400, 240))


def test_compare_mode_survives_a_scene_switch(session):
    _one_scene_state(session["scene"], (400, 240))
    assert session["scene"]["b_scene"].endswith("sparse.toml")


def test_swap_and_keep_in_the_window(session):
    assert session["swap"] == [32, 64]  # A had 64 and B 32 before the swap
    assert session["keep"]["diff_nonzero"] == 0  # B kept into A: identical sides


def test_gl_objects_stay_flat_when_b_is_edited_1000_times(session):
    counts = session["gl"]
    assert len(counts) >= 30
    assert all(c == counts[0] for c in counts), counts
    _one_scene_state(session["edited"], (160, 100))
