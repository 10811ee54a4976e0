"""Measure GPU time per pass and accuracy over sweeps of settings; write JSON, CSV, tables, plots."""
from __future__ import annotations

import json
import signal
import sys

from app.bench.configs import DEFAULT_FRAMES, DEFAULT_WARMUP, QUICK_FRAMES, QUICK_WARMUP, SUITES
from app.commands.common import add_common_arguments, common_settings
from app.errors import PsmlabError


def add_arguments(p):
    add_common_arguments(p)
    p.add_argument("--suite", default="all", choices=(*SUITES, "all"),
                   help="psm: PSM sweep + bandwidth probe; ssao: SSAO sweep; particles: GPU bounds, fit and sort "
                        "at 8K/100K/1M particles; screen: the composite and output passes by path (fragment, compute) "
                        "at 1920x1080 and 2560x1600; frame: the whole default frame at 1920x1080 per particle path, pipelined and "
                        "each pass alone; cpu: CPU time per frame; all (default)")
    p.add_argument("--quick", action="store_true", help="a tiny sweep with few frames (a smoke test; numbers mean nothing)")
    p.add_argument("--frames", type=int, default=None, help=f"timed frames per configuration (default {DEFAULT_FRAMES})")
    p.add_argument("--warmup", type=int, default=None, help=f"warm-up frames per configuration (default {DEFAULT_WARMUP})")
    p.add_argument("--out", default="bench-out", help="output folder (default bench-out/)")
    p.add_argument("--json", action="store_true", help="print the results document (results.json) on stdout")
    p.add_argument("--plots-dir", default=None, help="folder for the PNG plots (default OUT/plots; e.g. docs/plots)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots (made when matplotlib is installed)")
    p.add_argument("--no-fit", action="store_true",
                   help="after the SSAO sweep, skip fitting the texture-cache model (minutes of CPU on the measuring "
                        "machine); --merge fits it from the results on any machine")
    p.add_argument("--merge", nargs="+", default=None, metavar="RESULTS_JSON",
                   help="measure nothing: merge the results.json of runs of different suites on one GPU into --out, "
                        "the targets and tables recomputed over all of them")


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args) -> int:
    if args.merge is not None:
        return _merge(args)
    # The GPU side (moderngl, the renderer) loads only when the command runs, not for --help.
    from app.bench.run import run_bench
    from app.gpu.context import create_headless_context
    from app.gpu.timers import HISTORY

    common_settings(args)  # refuse a bad --scene / --preset / --set before the GPU starts
    quick = bool(args.quick)
    frames = args.frames if args.frames is not None else (QUICK_FRAMES if quick else DEFAULT_FRAMES)
    warmup = args.warmup if args.warmup is not None else (QUICK_WARMUP if quick else DEFAULT_WARMUP)
    if not 1 <= frames <= HISTORY:
        raise PsmlabError(f"--frames {frames}: expected 1 to {HISTORY} (the GPU timers keep {HISTORY} frames)")
    if warmup < 0:
        raise PsmlabError(f"--warmup {warmup}: expected 0 or more frames")
    suites = SUITES if args.suite == "all" else (args.suite,)
    made = _prepare_outputs(args)  # an unwritable --out fails now, not after the measurement
    # A time limit (timeout, a batch system) sends SIGTERM: stop like Ctrl-C and keep the results.
    signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        ctx = create_headless_context()
        try:
            doc = run_bench(ctx, args, suites, quick, frames, warmup)
        finally:
            ctx.release()
    except BaseException:  # an interrupt returns what was measured; this is a failure: no results
        from app.fileio import remove_made_folders

        remove_made_folders(made)
        raise
    return _report(doc, args)


def _prepare_outputs(args) -> list:
    """Make --out (and --plots-dir where plots are drawn) and check each takes a file; the
    folders made, for removal if the bench then fails with nothing written in them."""
    from app.fileio import prepare_folder, remove_made_folders

    made = prepare_folder(args.out)
    if args.plots_dir and not args.no_plots:
        try:
            made += prepare_folder(args.plots_dir)
        except BaseException:
            remove_made_folders(made)
            raise
    return made


def _merge(args) -> int:
    from app.bench.merge import merge_results

    _report(merge_results(args.merge), args)
    return 0  # the merge is whole even where a run it merged was interrupted (its notes say so)


def _report(doc, args) -> int:
    from app.bench.report import write_results

    written = write_results(doc, args.out, plots=not args.no_plots, plots_dir=args.plots_dir)
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        for t in doc["targets"]:
            if t["met"] is not None:
                print(f"{'met   ' if t['met'] else 'MISSED'} {t['target']}: {t['measured']:.3f} ({t['goal']})")
    for note in doc["notes"]:
        print(f"psmlab bench: note: {note}", file=sys.stderr)
    files = [written["json"], written["csv"], written["tables"], *written["plots"]]
    print(f"psmlab bench: {len(doc['configs']) + len(doc['cpu'])} configurations in {doc['wall_s']:.1f} s; wrote "
          + ", ".join(str(f) for f in files), file=sys.stderr)
    return 130 if doc["interrupted"] else 0
