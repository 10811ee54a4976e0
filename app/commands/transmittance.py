"""Sample the particle shadow (the technique psm.mode names) at world points through its GLSL
particle_transmittance() (app/shadows/sampling.py; .npy in, .npy out)."""
from __future__ import annotations

import io

import numpy as np

from app.commands.common import add_common_arguments, check_out_suffix, common_settings
from app.errors import PsmlabError

FLOAT32_MAX = float(np.finfo(np.float32).max)  # the GPU samples at float32 points


def add_arguments(p):
    add_common_arguments(p)
    p.add_argument("--points", required=True, help="input .npy of world points, shape (M, 3)")
    p.add_argument("--out", required=True, help="output .npy of transmittances, shape (M,), float32")


def load_points(path) -> np.ndarray:
    try:
        points = np.load(path, allow_pickle=False)
    except EOFError:  # numpy's word for a file of 0 bytes
        raise PsmlabError(f"--points {path}: the file is empty, expected a .npy array of shape (M, 3)") from None
    except (OSError, ValueError) as exc:
        raise PsmlabError(f"--points {path}: cannot read a .npy array: {exc}") from None
    if not isinstance(points, np.ndarray):  # an .npz archive loads as a mapping
        raise PsmlabError(f"--points {path}: expected a .npy array of shape (M, 3), not an .npz archive")
    if points.ndim != 2 or points.shape[1] != 3 or points.dtype.kind not in "fiu":
        raise PsmlabError(f"--points {path}: expected a numeric array of shape (M, 3), got {points.dtype} {points.shape}")
    if not np.isfinite(points).all():
        raise PsmlabError(f"--points {path}: contains NaN or Inf")
    if not (np.abs(points) <= FLOAT32_MAX).all():  # finite in float64, inf on the GPU
        raise PsmlabError(f"--points {path}: coordinates beyond float32's range (|x| <= {FLOAT32_MAX:.4g}), "
                          "which the GPU samples at")
    return points.astype(np.float64)


def run(args) -> int:
    from app.fileio import atomic_write_bytes
    from app.gpu.context import create_headless_context
    from app.shadows.sampling import sample_transmittance

    check_out_suffix(args.out, ".npy")
    scene, settings = common_settings(args)
    points = load_points(args.points)
    ctx = create_headless_context()
    try:
        t = sample_transmittance(ctx, scene, settings, points)
    finally:
        ctx.release()
    data = io.BytesIO()
    np.save(data, t.astype(np.float32))
    atomic_write_bytes(args.out, data.getvalue())
    return 0
