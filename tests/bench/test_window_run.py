"""app/bench/window_run.py: the window's frame rate at several particle counts under a private
Xvfb (the real window, UI drawn). Skipped without Xvfb, as the window tests are."""
from __future__ import annotations

import json
import shutil

import pytest

from app.bench import window_run


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="no Xvfb: `apt-get install -y xvfb xauth`")
def test_window_run_logs_each_count_and_keeps_going_after_a_refused_one(tmp_path):
    too_many = 16_777_217  # the schema's maximum + 1: refused before the window opens (exit 2)
    code = window_run.main(["--out", str(tmp_path), "--counts", f"64,{too_many}", "--size", "160x100",
                            "--frames", "4", "--set", "psm.resolution=32", "--set", "psm.depth=32",
                            "--set", "render.shadow_map_size=512", "--set", "ssao.samples=8"])
    assert code == 1  # one run failed
    log = json.loads((tmp_path / "window-pyglet-64.json").read_text())
    assert log["particles"] == 64 and log["window_size"] == [160, 100] and len(log["frame_ms"]) == 3
    assert not (tmp_path / f"window-pyglet-{too_many}.json").exists()
    rows = [line for line in (tmp_path / "window.md").read_text().splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 2
    assert rows[0].startswith("| 64 | pyglet | ") and "failed" not in rows[0]
    assert rows[1].startswith(f"| {too_many} | pyglet | failed (exit 2)") and "particles.count" in rows[1]


def test_window_run_headless_needs_no_x_server(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    code = window_run.main(["--out", str(tmp_path), "--counts", "64", "--size", "160x100", "--frames", "4",
                            "--window", "headless", "--xvfb", "/nonexistent/Xvfb",
                            "--set", "psm.resolution=32", "--set", "psm.depth=32",
                            "--set", "render.shadow_map_size=512", "--set", "ssao.samples=8"])
    assert code == 0
    log = json.loads((tmp_path / "window-headless-64.json").read_text())
    assert log["window_backend"] == "headless" and log["particles"] == 64 and len(log["frame_ms"]) == 3
    rows = [line for line in (tmp_path / "window.md").read_text().splitlines() if line.startswith("| 64 ")]
    assert len(rows) == 1 and rows[0].startswith("| 64 | headless | ")
