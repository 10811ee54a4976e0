"""The window's frame rate at several particle counts (issue 12), under a private Xvfb.

    python3 -m app.bench.window_run --out DIR [--counts 8192,1048576] [--size 1920x1080]
        [--frames 300] [--set KEY=VALUE ...] [--xvfb PATH] [--window pyglet|headless]

starts one Xvfb (``-displayfd``: it picks a free display), runs the real window (``psmlab
--frames N --frame-log``, vsync off, the UI drawn) once per particle count, and writes each
run's frame log (app/bench/window_log.py) as DIR/window-BACKEND-COUNT.json and a table of them as
DIR/window.md. On the GPU machine the window is a GLX one: the NVIDIA GLX library is picked
with ``__GLX_VENDOR_LIBRARY_NAME=nvidia`` and Xvfb runs from a prefix of carried packages
(docs/gpu-xvfb.sh, app/bench/xvfb_prefix.py); the table's device column says which renderer
each run drew on. ``--window headless`` runs the same viewer and UI in
an offscreen EGL framebuffer on the GPU, two frames in flight as a swap chain keeps them
(app/window.py), without an X server: the window's frame less its present. A run that fails
keeps its stderr in the table; the others still run.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from app import ROOT
from app.fileio import atomic_write_text

DEFAULT_COUNTS = (8192, 1_048_576)
SCREEN_MARGIN_PX = 64  # the X screen is a little larger than the window (no window manager)
RUN_TIMEOUT_S = 300


def start_xvfb(xvfb: str, size, extra=()):
    """An Xvfb on a free display; returns (process, ":N")."""
    w, h = size
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write_fd), "-screen", "0",
                             f"{w + SCREEN_MARGIN_PX}x{h + SCREEN_MARGIN_PX}x24", "-nolisten", "tcp", *extra],
                            pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    os.close(write_fd)
    with os.fdopen(read_fd) as f:
        number = f.readline().strip()
    if not number:
        err = proc.stderr.read().decode(errors="replace")[-2000:] if proc.stderr else ""
        proc.kill()
        raise SystemExit(f"window_run: Xvfb ({xvfb}) did not start:\n{err}")
    return proc, f":{number}"


def run_one(display: str | None, out: Path, count: int, size, frames: int, assignments, backend="pyglet") -> dict:
    log = out / f"window-{backend}-{count}.json"
    cmd = [sys.executable, "-m", "app", "--window", backend, "--frames", str(frames), "--frame-log", str(log),
           "--size", f"{size[0]}x{size[1]}", "--set", f"particles.count={count}"]
    for a in assignments:
        cmd += ["--set", a]
    env = dict(os.environ)
    if display is not None:
        env["DISPLAY"] = display
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    proc = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    if proc.returncode != 0 or not log.exists():
        return {"count": count, "window_backend": backend, "error": (proc.stderr or proc.stdout)[-1500:],
                "returncode": proc.returncode}
    return {"count": count, **json.loads(log.read_text())}


def table(results, command: str) -> str:
    lines = [f"command: `{command}`", "",
             "| particles | window | device | size | frame ms median [p10–p90] | fps (median) | fps (mean) | CPU render ms | CPU frame ms | GPU ms, sum of scopes |",
             "| ---: | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in results:
        if "error" in r:
            last = r["error"].splitlines()[-1] if r["error"] else ""
            lines.append(f"| {r['count']} | {r['window_backend']} | failed (exit {r['returncode']}): {last} | | | | | | | |")
            continue
        st, cpu = r["frame_ms_stats"], r["cpu_render_ms"]
        whole = r.get("cpu_frame_ms", {}).get("median_ms")  # logs written before it existed: —
        gpu = sum(v for v in r["gpu_ms"].values() if v is not None)
        lines.append(f"| {r['particles']} | {r.get('window_backend', 'pyglet')} | {r['device']} | {r['window_size'][0]}x{r['window_size'][1]} | "
                     f"{st['median_ms']:.2f} [{st['p10_ms']:.2f}–{st['p90_ms']:.2f}] | {r['fps_from_median']:.1f} | "
                     f"{r['fps_mean']:.1f} | {cpu['median_ms']:.2f} | {'—' if whole is None else f'{whole:.2f}'} | {gpu:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m app.bench.window_run", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--counts", default=",".join(map(str, DEFAULT_COUNTS)))
    p.add_argument("--size", default="1920x1080")
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--xvfb", default=shutil.which("Xvfb"), help="the Xvfb binary (default: on PATH)")
    p.add_argument("--xvfb-arg", dest="xvfb_args", action="append", default=[], help="extra Xvfb argument, as --xvfb-arg=-xkbdir (repeatable)")
    p.add_argument("--window", dest="backends", action="append", choices=("pyglet", "headless"), default=None,
                   help="pyglet: a window under the private Xvfb (default); headless: offscreen EGL, no X (repeatable)")
    args = p.parse_args(argv)
    backends = args.backends or ["pyglet"]
    if "pyglet" in backends and not args.xvfb:
        p.error("no Xvfb on PATH: pass --xvfb (or --window headless)")
    try:
        size = tuple(int(v) for v in args.size.lower().split("x"))
        counts = [int(c) for c in args.counts.split(",")]
    except ValueError:
        p.error(f"--size {args.size!r} / --counts {args.counts!r}: expected WxH and comma-separated integers")
    if len(size) != 2 or args.frames < 2:
        p.error("--size is WxH and --frames at least 2")
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    if "headless" in backends:
        results += [run_one(None, args.out, c, size, args.frames, args.assignments, "headless") for c in counts]
    if "pyglet" in backends:
        xvfb, display = start_xvfb(args.xvfb, size, args.xvfb_args)
        try:
            results += [run_one(display, args.out, c, size, args.frames, args.assignments) for c in counts]
        finally:
            xvfb.terminate()
            xvfb.wait(timeout=10)
    command = " ".join(["python3 -m app.bench.window_run", *(argv if argv is not None else sys.argv[1:])])
    atomic_write_text(args.out / "window.md", table(results, command))
    print(table(results, command))
    return 0 if all("error" not in r for r in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
