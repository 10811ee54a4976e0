"""What every command shares: the scene/preset/--set/--time/--size arguments and the settings
they make (through app.settings.layered_settings, the one layering)."""
from __future__ import annotations

import argparse

from app import DEFAULT_SCENE
from app.errors import PsmlabError
from app.scene import load_scene
from app.settings import layered_settings


def add_common_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    p.add_argument("--preset", help="preset TOML file of settings, applied over the scene's")
    p.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE",
                   help="override one setting (repeatable); `psmlab settings` lists every key")


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """--scene, --time, --size: what every command shares, also one (compare) whose presets
    and --set are per side."""
    p.add_argument("--scene", default=str(DEFAULT_SCENE), help="scene TOML file (default: assets/scenes/default.toml)")
    p.add_argument("--time", type=float, default=None, help="scene time in seconds (sets render.time)")
    p.add_argument("--size", default=None, metavar="WxH", help="render size (sets render.size)")


def user_layer(args) -> dict:
    """The keyword arguments of layered_settings that the command line gives."""
    return dict(preset=getattr(args, "preset", None), assignments=getattr(args, "assignments", None) or (),
                time=getattr(args, "time", None), size=getattr(args, "size", None))


def check_out_suffix(path, *suffixes: str) -> None:
    """Refuse an --out whose name says another format than the one written (T.png holding .npy
    bytes would open as a broken image), before any rendering: capture and compare refuse a
    bad extension the same way."""
    if not str(path).lower().endswith(tuple(suffixes)):
        raise PsmlabError(f"--out {path}: expected a {' or '.join(suffixes)} file name")


def common_settings(args):
    """(scene, settings) from --scene, then --preset, --set, --time, --size, in that order."""
    scene = load_scene(args.scene)
    return scene, layered_settings(scene.settings, **user_layer(args))
