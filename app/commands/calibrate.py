"""Measure this GPU's device profile: the value each `auto` setting takes here (app/profile.py).

psmlab calibrate                         # this GPU at 1920x1080 on the default scene, into the user's config
psmlab calibrate --size 640x360 --frames 8 --out p.toml
psmlab calibrate --from-bench results.json --out assets/profiles/nvidia-h200.toml   # from a bench run
"""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

from app.commands.common import add_common_arguments, check_out_suffix, common_settings
from app.errors import PsmlabError

DEFAULT_SIZE = "1920x1080"


def add_arguments(p):
    add_common_arguments(p)
    p.add_argument("--frames", type=int, default=20, help="timed frames per candidate (default 20)")
    p.add_argument("--warmup", type=int, default=5, help="frames before timing each candidate (default 5)")
    p.add_argument("--keys", default=None, metavar="K1,K2",
                   help="measure only these path keys (the others keep the profile's or their reference)")
    p.add_argument("--out", default=None, help="profile TOML to write (default: the user's config directory, "
                                               "$XDG_CONFIG_HOME/psmlab/profiles/)")
    p.add_argument("--from-bench", default=None, metavar="RESULTS.json",
                   help="make the profile from a `psmlab bench` results document instead of measuring")
    p.add_argument("--commit", default="", help="with --from-bench: the commit the bench run measured")
    p.add_argument("--json", action="store_true", help="print the profile as JSON instead of a table")


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent)
        return out.stdout.strip() if out.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def run(args) -> int:
    from app.bench.calibrate import calibrate, plan, profile_from_bench, profile_table, steps_of
    from app.bench.progress import Progress
    from app.fileio import atomic_write_text
    from app.profile import PATH_KEY_BY_NAME, forget_cached, profile_file_name, user_profile_dir

    if args.out is not None:
        check_out_suffix(args.out, ".toml")
    if args.frames < 1 or args.warmup < 0:
        raise PsmlabError(f"--frames {args.frames} --warmup {args.warmup}: expected at least 1 frame and 0 warm-up")
    keys = None
    if args.keys:
        keys = [k.strip() for k in args.keys.split(",") if k.strip()]
        unknown = [k for k in keys if k not in PATH_KEY_BY_NAME]
        if unknown:
            raise PsmlabError(f"--keys: {', '.join(unknown)} not a setting auto resolves (those are: "
                              f"{', '.join(PATH_KEY_BY_NAME)})")
    if args.from_bench:
        from app.bench.merge import load_results

        command = f"psmlab calibrate --from-bench {args.from_bench}" + (f" --out {args.out}" if args.out else "")
        prof = profile_from_bench(load_results(args.from_bench), command, args.commit)
        if not prof.renderer:
            raise PsmlabError(f"{args.from_bench}: no device.renderer in the results document")
    else:
        from app.gpu.context import create_headless_context

        if args.size is None:
            args.size = DEFAULT_SIZE
        scene, settings = common_settings(args)
        ctx = create_headless_context()
        progress = Progress(steps_of(plan(keys)))
        command = "psmlab calibrate " + " ".join(f"--{k} {v}" for k, v in (("size", args.size), ("frames", args.frames),
                                                                           ("warmup", args.warmup)))
        try:
            prof = calibrate(ctx, scene, settings, frames=args.frames, warmup=args.warmup, keys=keys,
                             progress=progress, commit=_commit(), command=command)
        finally:
            progress.close()
            ctx.release()
        prof.size = tuple(settings["render.size"])
    out = Path(args.out) if args.out else user_profile_dir() / profile_file_name(prof.renderer)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PsmlabError(f"{out.parent}: cannot make the profile's folder: {exc.strerror or exc}") from None
    atomic_write_text(out, prof.to_toml())
    forget_cached()
    if args.json:
        print(json.dumps({"renderer": prof.renderer, "file": str(out),
                          "choices": {k: {"value": c.value if not isinstance(c.value, dict) else
                                          {str(a): b for a, b in c.value.items()}, "decided_by": c.decided_by,
                                          "ms": c.ms} for k, c in prof.choices.items()}}, indent=1))
    else:
        print("\n".join(profile_table(prof)))
        print(f"\nwrote {out}")
    return 0
