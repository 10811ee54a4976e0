"""Render headless (EGL, no display) and write a PNG, or a buffer (--view) as 16-bit PNG / .npy."""
from __future__ import annotations

from app.commands.common import add_common_arguments, check_out_suffix, common_settings


def add_arguments(p):
    add_common_arguments(p)
    p.add_argument("--frames", type=int, default=None, help="frames to render before reading (sets render.frames)")
    p.add_argument("--view", default="color", help="color (default), ao, linear_depth, normal, shadow_map")
    p.add_argument("--out", required=True, help="output file: .png, or .npy for a raw float buffer")
    p.add_argument("--json", action="store_true", help="print the settings used and the per-pass GPU timings")


def run(args) -> int:
    from app.capture import capture, to_json
    from app.gpu.context import create_headless_context

    check_out_suffix(args.out, ".png", ".npy")  # before the render, not after it
    scene, settings = common_settings(args)
    if args.frames is not None:
        settings.set("render.frames", args.frames, "--frames")
    ctx = create_headless_context()
    try:
        result = capture(ctx, scene, settings, args.out, args.view, with_report=args.json)
    finally:
        ctx.release()
    if args.json:
        print(to_json(result))
    return 0
