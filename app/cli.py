"""The front door. ``psmlab`` opens the window; subcommands run headless:

  psmlab [--scene F] [--set K=V ...] [--preset P] [--frames N [--screenshot FILE] [--frame-log F.json]] [--window pyglet|headless] [--debug-view NAME]
  psmlab capture [...] --out FILE.png [--view NAME] [--json]
  psmlab export-particles [...] --out P.npz
  psmlab transmittance [...] --points X.npy --out T.npy
  psmlab bench [--suite psm|ssao|all] [--quick] ...
  psmlab accuracy [--suite psm|ssao|all]  (error tables against the exact references)
  psmlab compare [--a-preset P --a-set K=V ... --b-preset P --b-set K=V ...] --out F.png [--view split|diff] [--json]
  psmlab settings            (the schema as a Markdown table)

Every subcommand lives in app/commands/<name>.py (add_arguments, run). A PsmlabError
anywhere becomes its message on stderr and exit code 2, with no traceback.
"""
from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from app import __version__
from app.commands.common import add_common_arguments, common_settings
from app.errors import PsmlabError
from app.settings import layered_settings

# subcommand -> module under app.commands
COMMANDS = {
    "capture": "capture",
    "export-particles": "export_particles",
    "transmittance": "transmittance",
    "bench": "bench",
    "accuracy": "accuracy",
    "compare": "compare",
    "settings": "settings_doc",
    "calibrate": "calibrate",
}


class _Parser(argparse.ArgumentParser):
    """argparse exits with 2 on bad usage already; keep its message one line, ours, naming the
    command it came from and where its arguments are listed (argparse's usage block goes)."""

    def error(self, message):
        raise PsmlabError(usage_error(self.prog, message))


def usage_error(prog: str, message: str) -> str:
    sub = prog.removeprefix("psmlab").strip()
    return f"{sub + ': ' if sub else ''}{message} (`{prog} --help` lists its arguments)"


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="psmlab", description="Particle Shadow Mapping and interleaved SSAO: view, tune, measure.")
    p.add_argument("--version", action="version", version=f"psmlab {__version__}")
    add_common_arguments(p)
    p.add_argument("--frames", type=int, default=None, help="run N frames, then exit (with --screenshot: save the window)")
    p.add_argument("--screenshot", default=None, help="PNG path for the window image after --frames")
    p.add_argument("--frame-log", default=None, metavar="FILE",
                   help="with --frames: write the frame intervals (the window's frame rate, vsync off) and GPU times as JSON")
    p.add_argument("--window", dest="window_backend", default="pyglet", choices=("pyglet", "headless"),
                   help="pyglet: a desktop window (default); headless: the same viewer and UI in an offscreen "
                        "EGL framebuffer, for --frames runs where no display reaches the GPU")
    p.add_argument("--debug-view", default=None, help="open with this debug view shown")
    p.add_argument("--compare-set", dest="compare_assignments", action="append", default=None, metavar="KEY=VALUE",
                   help="open in compare mode, B = the settings above with this override (repeatable; "
                        "`--compare-set render.animate=false` for B = A)")
    p.add_argument("--compare-view", default=None, choices=("split", "diff", "flicker"),
                   help="compare mode's viewport (opens compare mode with B = A when no --compare-set)")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    for name, module in COMMANDS.items():
        if importlib.util.find_spec(f"app.commands.{module}") is None:
            continue  # a command whose module is not in this checkout
        mod = importlib.import_module(f"app.commands.{module}")
        sp = sub.add_parser(name, help=(mod.__doc__ or "").strip().splitlines()[0])
        mod.add_arguments(sp)
        sp.set_defaults(_module=mod)
    return p


def main(argv=None) -> int:
    real_stdout, sys.stdout = sys.stdout, _GuardedStdout(sys.stdout)
    try:
        try:
            parser = build_parser()
            args, unknown = parser.parse_known_args(argv)
            if unknown:  # argparse would blame the top level for a subcommand's unknown option
                prog = f"psmlab {args.command}" if args.command else "psmlab"
                raise PsmlabError(usage_error(prog, f"unrecognized arguments: {' '.join(unknown)}"))
            if args.command is None:
                return _window(args)
            return int(args._module.run(args) or 0)
        finally:
            sys.stdout.flush()  # a full disk shows here, not as "Exception ignored" at exit
    except PsmlabError as exc:
        print(f"psmlab: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except _StdoutFailed as failed:
        _discard_stdout(real_stdout)
        if isinstance(failed.error, BrokenPipeError):
            return SIGPIPE_EXIT  # the reader left (`psmlab settings | head -1`): what it read is what it wanted
        print(f"psmlab: error: cannot write to standard output: {failed.error.strerror or failed.error}",
              file=sys.stderr)
        return PsmlabError.exit_code
    except KeyboardInterrupt:
        return 130
    finally:
        sys.stdout = real_stdout


SIGPIPE_EXIT = 128 + 13  # what a shell reports for a tool that SIGPIPE ended (cat, yes), quietly


class _StdoutFailed(BaseException):
    """A write to standard output failed. A BaseException, like KeyboardInterrupt, so that no
    command's ``except Exception`` (or PsmlabError: a bench configuration's) takes it for its own."""

    def __init__(self, error: OSError):
        super().__init__(error)
        self.error = error


class _GuardedStdout:
    """sys.stdout while a command runs: a failed write (a full disk, a closed pipe) becomes
    _StdoutFailed, told apart from any OSError of the command's own files."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        return self._guard(self._stream.write, text)

    def flush(self):
        return self._guard(self._stream.flush)

    def __getattr__(self, name):
        return getattr(self._stream, name)

    @staticmethod
    def _guard(call, *args):
        try:
            return call(*args)
        except OSError as exc:
            raise _StdoutFailed(exc) from None


def _discard_stdout(stream) -> None:
    """Point standard output at /dev/null: the interpreter flushes what is left in its buffer at
    exit, which would fail again with an "Exception ignored" message (Python's own recipe)."""
    import os

    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return  # not a file (a test's capture): nothing flushes it at exit
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def _window(args) -> int:
    if args.screenshot and not args.frames:
        raise PsmlabError("--screenshot needs --frames N (how many frames to run before saving)")
    if args.frame_log and not args.frames:
        raise PsmlabError("--frame-log needs --frames N (how many frames to time)")
    if args.frames is not None and args.frames < 1:
        raise PsmlabError(f"--frames {args.frames}: expected a positive number of frames")
    if args.window_backend == "headless" and not args.frames:
        raise PsmlabError("--window headless needs --frames N: it has no display to close it from")
    scene, settings = common_settings(args)  # refuse bad input before a window opens
    compare_b = None
    if args.compare_assignments is not None or args.compare_view is not None:
        try:
            compare_b = layered_settings(settings.as_dict(), assignments=args.compare_assignments or ())
        except PsmlabError as exc:
            raise PsmlabError(f"--compare-set (side B): {exc}") from None
    from app.window import run_window

    return run_window(args.scene, settings, frames=args.frames, screenshot=args.screenshot,
                      debug_view=args.debug_view, preset=args.preset, compare_b=compare_b,
                      compare_view=args.compare_view, frame_log=args.frame_log, backend=args.window_backend)
