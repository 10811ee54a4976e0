"""An Xvfb that runs from a prefix of unpacked Debian packages (issue 12: the window's frame rate
on the GPU machine, a GLX window under Xvfb with NVIDIA's GLX library).

    python3 -m app.bench.xvfb_prefix ROOT

ROOT holds the packages of docs/gpu-xvfb.sh unpacked with ``dpkg -x`` (nothing goes into ``/``,
which they could break). This makes, beside them:

  ROOT/Xvfb        a wrapper to run in place of ``Xvfb``: the prefix's libraries, Mesa's DRI
                   drivers (the server's own GLX: LIBGL_DRIVERS_PATH, which Xvfb reads), its
                   ``xkbcomp`` on PATH and its keymaps (``-xkbdir``); the GLX vendor a client
                   picks (``__GLX_VENDOR_LIBRARY_NAME``) is not passed to the server;
  ROOT/Xvfb.bin    a copy of the prefix's Xvfb whose compiled-in XKB binary directory
                   (``/usr/bin``, where it runs ``xkbcomp`` from) is emptied, so that it runs
                   the ``xkbcomp`` on PATH;
  ROOT/client-lib  links to the X client libraries only (Xlib, xcb and the extensions pyglet
                   and a GLX client load), for the window's LD_LIBRARY_PATH, so that the
                   client's other libraries stay the machine's own.
"""
from __future__ import annotations

import argparse
import os
import re
import stat
import sys
from pathlib import Path

LIB_DIRS = ("usr/lib/x86_64-linux-gnu", "lib/x86_64-linux-gnu")
DRI_DIR = "usr/lib/x86_64-linux-gnu/dri"
XKB_DATA = "usr/share/X11/xkb"
# The server's XKB directories are compiled in side by side: XKB_BIN_DIRECTORY then
# XKB_BASE_DIRECTORY, each NUL-terminated.
XKB_DIRS = re.compile(rb"(?<=\x00)/usr/bin\x00(?=/usr/share/X11/xkb\x00)")
# sonames the window's process may take from the prefix (pyglet's xlib backend, a GLX client)
CLIENT_LIBS = re.compile(r"^lib(X11|X11-xcb|xcb|xcb-[a-z0-9]+|Xau|Xdmcp|Xext|Xi|Xinerama|Xcursor|Xrandr|"
                         r"Xrender|Xfixes|Xxf86vm|bsd|md)\.so\.\d+$")


class PrefixError(Exception):
    pass


def patch_xkb_bin_directory(blob: bytes) -> bytes:
    """``blob`` (an Xvfb binary) with its XKB binary directory emptied: the server then runs
    ``xkbcomp`` by name, found on PATH. Refuses unless the directory string appears once."""
    hits = [m.start() for m in XKB_DIRS.finditer(blob)]
    if len(hits) != 1:
        raise PrefixError(f"expected one '/usr/bin' XKB directory beside '/usr/share/X11/xkb' in the Xvfb binary, "
                          f"found {len(hits)}: not an Xvfb this script knows")
    at = hits[0]
    return blob[:at] + b"\x00" * len(b"/usr/bin") + blob[at + len(b"/usr/bin"):]


def wrapper_text() -> str:
    libs = ":".join(f"$R/{d}" for d in LIB_DIRS)
    return (
        "#!/bin/sh\n"
        "# Xvfb from this prefix (app/bench/xvfb_prefix.py made it)\n"
        'R=$(dirname "$(readlink -f "$0")")\n'
        "unset __GLX_VENDOR_LIBRARY_NAME\n"
        f'export LD_LIBRARY_PATH="{libs}${{LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}}"\n'
        f'export LIBGL_DRIVERS_PATH="$R/{DRI_DIR}"\n'
        'export PATH="$R/usr/bin:$PATH"\n'
        f'exec "$R/Xvfb.bin" -xkbdir "$R/{XKB_DATA}" "$@"\n'
    )


def client_libs(root: Path) -> list[Path]:
    """The prefix's X client libraries (by soname link or file), one per soname."""
    found = {}
    for d in LIB_DIRS:
        for f in sorted((root / d).glob("lib*.so.*")):
            if CLIENT_LIBS.match(f.name) and f.name not in found:
                found[f.name] = f
    return list(found.values())


def make_prefix(root: Path) -> list[str]:
    """Writes ROOT/Xvfb, ROOT/Xvfb.bin and ROOT/client-lib; returns what it made, one line each."""
    xvfb = root / "usr/bin/Xvfb"
    if not xvfb.is_file():
        raise PrefixError(f"{xvfb}: no Xvfb in the prefix (unpack the packages of docs/gpu-xvfb.sh first)")
    missing = [p for p in ("usr/bin/xkbcomp", XKB_DATA, f"{DRI_DIR}/swrast_dri.so") if not (root / p).exists()]
    if missing:
        raise PrefixError(f"{root}: the prefix lacks {', '.join(missing)}")
    patched = root / "Xvfb.bin"
    patched.write_bytes(patch_xkb_bin_directory(xvfb.read_bytes()))
    patched.chmod(patched.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    wrapper = root / "Xvfb"
    wrapper.write_text(wrapper_text())
    wrapper.chmod(0o755)
    links = root / "client-lib"
    links.mkdir(exist_ok=True)
    for old in links.iterdir():
        old.unlink()
    made = client_libs(root)
    for f in made:
        os.symlink(os.path.relpath(f.resolve(), links), links / f.name)
    return [f"{wrapper}: runs {patched} with the prefix's libraries, DRI drivers, xkbcomp and keymaps",
            f"{links}: {len(made)} X client libraries ({', '.join(f.name for f in made)})"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python3 -m app.bench.xvfb_prefix", description=__doc__.split("\n\n")[0])
    p.add_argument("root", type=Path, help="the folder the packages were unpacked into (dpkg -x DEB ROOT)")
    args = p.parse_args(argv)
    try:
        for line in make_prefix(args.root):
            print(line)
    except (PrefixError, OSError) as exc:
        print(f"xvfb_prefix: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
