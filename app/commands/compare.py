"""A/B compare headless: settings A and B on one scene state, the split or difference image, both costs and errors.

Each side is layered like every command's settings (app.settings.layered_settings): the scene's
[settings], then --a-preset / --b-preset, then --a-set / --b-set; --time and --size apply to
both. B starts from A's layers unless --b-from-defaults is given, so `--b-set K=V` names just
what B changes.
"""
from __future__ import annotations

import math

from app.commands.common import add_scene_arguments, check_out_suffix
from app.compare import DEFAULT_DIFF_SCALE
from app.errors import PsmlabError
from app.settings import layered_settings

OUT_VIEWS = ("split", "diff", "a", "b")


def add_arguments(p):
    add_scene_arguments(p)  # --scene, --time, --size: for both sides
    for side in ("a", "b"):
        p.add_argument(f"--{side}-preset", default=None, help=f"preset TOML file of settings for side {side.upper()}")
        p.add_argument(f"--{side}-set", dest=f"{side}_assignments", action="append", default=[], metavar="KEY=VALUE",
                       help=f"override one setting of side {side.upper()} (repeatable)")
    p.add_argument("--b-from-defaults", action="store_true",
                   help="B starts from the scene's settings instead of A's preset and --a-set")
    p.add_argument("--frames", type=int, default=None, help="frames each side renders before reading (sets render.frames)")
    p.add_argument("--out", default=None, help="PNG of the comparison (see --view), its sides named in its top corners")
    p.add_argument("--view", default="split", help="split (A left, B right; default), diff (B - A, colour-mapped), a, b")
    p.add_argument("--divider", type=float, default=0.5, help="split: where A ends, a fraction of the width (0..1)")
    p.add_argument("--scale", type=float, default=DEFAULT_DIFF_SCALE,
                   help="diff: 8-bit difference at the ends of the colour scale (default 32)")
    p.add_argument("--json", action="store_true", help="print both settings, timings, memory, difference and errors")
    p.add_argument("--no-errors", action="store_true", help="with --json: skip the errors against the references")


def side_settings(scene, args):
    """(A, B) Settings through the one layering; B over A's settings unless --b-from-defaults."""
    common = dict(time=args.time, size=args.size)
    a = _side("A", lambda: layered_settings(scene.settings, preset=args.a_preset, assignments=args.a_assignments, **common))
    base = scene.settings if args.b_from_defaults else a.as_dict()
    b = _side("B", lambda: layered_settings(base, preset=args.b_preset, assignments=args.b_assignments, **common))
    if args.frames is not None:
        for s in (a, b):
            s.set("render.frames", args.frames, "--frames")
    return a, b


def _side(name, make):
    """A refusal names the side it came from (--a-set / --b-preset ...): a bad setting, or one
    the GPU refuses when the side renders (--b-set particles.count=16000000). Same error class."""
    try:
        return make()
    except PsmlabError as exc:
        flag = f"--{name.lower()}-set / --{name.lower()}-preset"
        raise type(exc)(f"side {name} ({flag}): {exc}") from None


def check_args(args):
    if args.view not in OUT_VIEWS:
        raise PsmlabError(f"--view {args.view!r} is not allowed: expected one of {', '.join(OUT_VIEWS)}")
    # argparse's float() takes "inf" and "nan": a scale of inf maps every difference to white
    if not (math.isfinite(args.divider) and 0.0 <= args.divider <= 1.0):
        raise PsmlabError(f"--divider {args.divider}: expected a fraction of the width in [0, 1]")
    if not (math.isfinite(args.scale) and args.scale > 0):
        raise PsmlabError(f"--scale {args.scale}: expected a positive, finite 8-bit difference")
    if args.out is not None:
        check_out_suffix(args.out, ".png")
    if args.out is None and not args.json:
        raise PsmlabError("compare: nothing to write: give --out F.png, --json, or both")


def run(args) -> int:
    from app.scene import load_scene

    check_args(args)
    scene = load_scene(args.scene)
    a, b = side_settings(scene, args)
    from app.capture import to_json
    from app.gpu.context import create_headless_context

    ctx = create_headless_context()
    try:
        report = compare_headless(ctx, scene, a, b, args)
    finally:
        ctx.release()
    if args.json:
        print(to_json(report))
    return 0


def compare_headless(ctx, scene, a, b, args) -> dict:
    """Render both sides render.frames times, write --out, return the report."""
    from app.compare import Compare
    from app.gpu.context import describe

    cmp = Compare(ctx, scene, a, b)
    try:
        for _ in range(a["render.frames"]):  # Compare.render, one side at a time: a refusal names its side
            t = float(cmp.a.settings["render.time"])
            _side("A", lambda: cmp.a.render(t))
            _side("B", lambda: cmp.render_b(t))
        ctx.finish()
        for r in (cmp.a, cmp.b):
            r.timers.drain()
        if args.out is not None:
            from app.compare import labelled

            write_png(args.out, labelled(cmp.image(args.view, args.divider, args.scale), args.view, args.divider))
        report = cmp.report(with_errors=args.json and not args.no_errors)
        report.update({"device": describe(ctx), "view": args.view, "out": args.out})
        return report
    finally:
        cmp.release()


def write_png(path, rgb) -> None:
    import io

    from PIL import Image

    from app.fileio import atomic_write_bytes

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    atomic_write_bytes(path, buf.getvalue())
