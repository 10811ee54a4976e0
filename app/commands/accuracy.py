"""Print the accuracy tables: PSM error vs resolution and format, every particle-shadow
technique's error and memory on four scenes (--suite techniques, with --plots DIR: the error
against memory Pareto plot and transmittance along one light ray per scene), SSAO error vs
radius, the off-screen particle paths against the full-res draw (Markdown)."""
from __future__ import annotations

import sys
from pathlib import Path

from app.commands.common import add_common_arguments, common_settings, user_layer

PSM_SIZES = (64, 128, 256)
PSM_FORMATS = ("rgba8", "optical_depth")
PSM_VOXELIZE = ("compute", "binned")  # the raster path's errors differ by 8-bit blending (tests/shadows/psm)
SSAO_RADII_PX = (4, 8, 16, 32, 64, 128)


def add_arguments(p):
    add_common_arguments(p)
    p.add_argument("--suite", choices=("psm", "techniques", "ssao", "fetch", "particles", "extremes", "all"), default="all",
                   help="all: every suite but extremes (the techniques at five extremes of the default scene, "
                   "app/shadows/extremes.py: a few minutes on llvmpipe)")
    p.add_argument("--plots", metavar="DIR", help="--suite techniques: write techniques_memory.png (error against "
                   "memory) and techniques_ray.png (T along a light ray against the exact reference) there")
    p.add_argument("--faint", action="store_true",
                   help="PSM table also at particles.alpha=0.002, where 8-bit blending loses faint particles")


def run(args) -> int:
    scene, settings = common_settings(args)
    if args.suite in ("psm", "all"):
        # a --set psm.voxelize=... names the one voxelization to tabulate
        named = any(str(a).split("=", 1)[0].strip() == "psm.voxelize" for a in getattr(args, "assignments", None) or ())
        print(psm_table(scene, settings, args.faint, (settings["psm.voxelize"],) if named else PSM_VOXELIZE))
    if args.suite in ("techniques", "all"):
        print(techniques_table(args, settings))
    if args.suite in ("fetch", "all"):
        print(fetch_table(scene, settings))
    if args.suite in ("ssao", "all"):
        print(ssao_table(scene, settings))
    if args.suite in ("particles", "all"):
        print(particles_table(scene, settings))
    if args.suite == "extremes":
        print(extremes_table(scene, settings))
    return 0


def extremes_table(scene, settings) -> str:
    from app.shadows.extremes import EXTREMES, extremes_table as table, format_extremes_table

    return ("Every technique and PSM format at the extremes (" + ", ".join(EXTREMES) + "): cloud RMSE / max "
            "|T - T_ref| (exact float64 reference)\n\n" + format_extremes_table(table(scene, settings)) + "\n")


def fetch_table(scene, settings) -> str:
    """What per-particle fetch (psm.fetch=particle, one PSM sample at the centre) loses against
    per-pixel fetch: the difference of the final images over the pixels particles cover."""
    import numpy as np

    from app.capture import render_headless
    from app.gpu.context import create_headless_context

    ctx = create_headless_context()
    images = {}
    try:
        for name, overrides in (("pixel", {"psm.fetch": "pixel"}), ("particle", {"psm.fetch": "particle"}),
                                ("none", {"particles.count": 0})):
            s = settings.copy()
            s.update({"psm.mode": "psm", "ssao.blur": False, **overrides})
            renderer, _ = render_headless(ctx, scene, s)
            images[name] = renderer.read_color()[..., :3].astype(np.float64)
            renderer.release()
    finally:
        ctx.release()
    return format_fetch_table(images["pixel"], images["particle"], images["none"], settings["render.size"])


def format_fetch_table(pixel, particle, none, size) -> str:
    """The fetch table of the three final images (float RGB): per-particle against per-pixel
    over the pixels particles cover. A view where particles cover nothing (particles.count=0,
    a camera turned away) is a valid scene: its row says so, with no statistics ("—")."""
    import numpy as np

    covered = np.abs(pixel - none).max(axis=2) > 2
    diff = np.abs(particle - pixel).max(axis=2)[covered]
    w, h = size
    if diff.size:
        row = f"| {diff.mean():.2f} | {np.percentile(diff, 99):.1f} | {diff.max():.0f} | {(diff > 8).mean():.1%} |"
    else:
        row = "| — | — | — | — |"
    return ("psm.fetch: per-particle against per-pixel, final image (8-bit), over the "
            f"{int(covered.sum())} pixels particles cover at {w}x{h}\n\n"
            "| mean abs diff | p99 | max | pixels off by > 8 |\n| --- | --- | --- | --- |\n" + row + "\n")


def particles_table(scene, settings) -> str:
    """particles.resolution half / quarter (edge refinement off and on) against full."""
    from app.gpu.context import create_headless_context
    from app.passes.particles_error import format_particle_errors, particle_errors

    ctx = create_headless_context()
    try:
        return format_particle_errors(particle_errors(ctx, scene, settings), settings["render.size"])
    finally:
        ctx.release()


def psm_table(scene, settings, faint: bool, voxelizations=PSM_VOXELIZE) -> str:
    from app.reference.transmittance import format_error_table
    from app.shadows.accuracy import error_table

    alphas = [settings["particles.alpha"]] + ([0.002] if faint else [])
    runs = []
    for alpha in alphas:
        for n in PSM_SIZES:
            for fmt in PSM_FORMATS:
                for voxelize in voxelizations:
                    s = settings.copy()
                    s.update({"psm.mode": "psm", "psm.resolution": n, "psm.depth": n, "psm.format": fmt,
                              "psm.voxelize": voxelize, "particles.alpha": alpha})
                    runs.append(s)
    return "PSM: |T_psm - T_ref| (exact float64 reference)\n\n" + format_error_table(error_table(scene, runs)) + "\n"


def techniques_table(args, settings) -> str:
    from app import SCENE_DIR
    from app.bench.plots import write_technique_plots
    from app.scene import load_scene
    from app.settings import layered_settings
    from app.shadows.accuracy import (TECHNIQUE_SCENE_OVERRIDES, TECHNIQUE_SCENES, format_technique_front,
                                      format_technique_table, technique_table)

    scenes, base = {}, {}
    for name in TECHNIQUE_SCENES:
        dense = name == "dense" or name in TECHNIQUE_SCENE_OVERRIDES  # thick: the dense scene, made opaque
        scene = load_scene(args.scene if dense else SCENE_DIR / f"{name}.toml")
        scenes[name] = scene
        base[name] = settings.copy() if dense else layered_settings(scene.settings, **user_layer(args))
        base[name].update(TECHNIQUE_SCENE_OVERRIDES.get(name, {}), where=f"accuracy techniques ({name})")
    rows = technique_table(scenes, base)
    out = ("Every technique: |T - T_ref| (exact float64 reference) and GPU memory; dense = "
           f"{Path(args.scene).name}, thick = it with " + ", ".join(f"{k}={v}" for k, v in TECHNIQUE_SCENE_OVERRIDES["thick"].items())
           + "\n\n" + format_technique_table(rows) + "\n\nCloud RMSE per scene (memory on the dense scene), and the share of "
           "the thick scene's fully lit cloud points (exact T > 0.99) read below 0.5:\n\n" + format_technique_front(rows) + "\n")
    if args.plots:
        paths, note = write_technique_plots(rows, scenes, base, args.plots)
        # on stderr: the table on stdout is what `make technique-plots` writes to docs/plots/techniques.md
        print("".join(f"wrote {p}\n" for p in paths) + (note + "\n" if note else ""), end="", file=sys.stderr)
    return out


def ssao_table(scene, settings) -> str:
    from app.gpu.context import create_headless_context
    from app.ssao.reference import REFERENCE_SAMPLES, ao_error_table, error_table_markdown
    from app.renderer import Renderer

    ctx = create_headless_context()
    s = settings.copy()
    s.update({"ssao.blur": False})
    renderer = Renderer(ctx, scene, s)
    try:
        rows = ao_error_table(renderer, radii=SSAO_RADII_PX, samples=s["ssao.samples"], jitter_tile=s["ssao.jitter_tile"])
    finally:
        renderer.release()
        ctx.release()
    w, h = s["render.size"]
    return (f"SSAO at {w}x{h}, {s['ssao.samples']} samples, against a {REFERENCE_SAMPLES}-sample unjittered reference; "
            "cells: mean |AO - ref| over surfaces / p99 / mean where the reference is occluded\n\n"
            + error_table_markdown(rows) + "\n")
