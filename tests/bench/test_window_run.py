"""app/bench/window_run.py: the window's frame rate at several particle counts under a private
Xvfb (the real window, UI drawn). Skipped without Xvfb, as the window tests are."""
from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

import pytest

from app.bench import window_run
from app.bench.window_log import FrameLog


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
    # each kept interval holds its frame's CPU time and the swap after it
    assert log["cpu_frame_ms"]["n"] == 2 and 0 < log["cpu_frame_ms"]["median_ms"] <= log["frame_ms_stats"]["median_ms"]
    rows = [line for line in (tmp_path / "window.md").read_text().splitlines() if line.startswith("| 64 ")]
    assert len(rows) == 1 and rows[0].startswith("| 64 | headless | ")


def test_frame_log_pairs_each_interval_with_the_cpu_time_of_the_frame_it_ends():
    log = FrameLog(frames=8)  # warm-up: 8 // 4 = 2 intervals left out
    t, cpu = 0.0, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    for ms in cpu:
        t += (ms + 10.0) / 1e3  # each frame: its CPU time, then 10 ms of swap
        log.presented(now_s=t, cpu_ms=ms)
    frame = {"particles.count": 64}
    renderer = SimpleNamespace(ctx=SimpleNamespace(info={}), settings={"render.size": (4, 4)}, last_frame=frame,
                               timers=SimpleNamespace(cpu_ms=[0.5] * 8), timings=lambda: [])
    doc = log.document(renderer, (4, 4), "headless")
    # intervals 2..6 are kept; interval j ends with frame j + 1, whose CPU times are 4..8 ms
    assert len(doc["frame_ms"]) == 7 and doc["frame_ms"][2] == pytest.approx(14.0)
    assert doc["cpu_frame_ms"]["n"] == 5 and doc["cpu_frame_ms"]["median_ms"] == pytest.approx(6.0)
    assert doc["frame_ms_stats"]["median_ms"] == pytest.approx(16.0)
