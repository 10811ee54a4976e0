"""Write the particles and the light exactly as the renderer uses them (.npz: position, radius, alpha, light_dir)."""
from __future__ import annotations

import io

import numpy as np

from app.commands.common import add_common_arguments, common_settings


def add_arguments(p):
    add_common_arguments(p)
    p.add_argument("--out", required=True, help="output .npz: position (N,3), radius (N,), alpha (N,), light_dir (3,)")


def export_particles(scene, settings) -> dict:
    """The arrays written by the command: the renderer's particles at render.time (float32, as
    uploaded) and the unit direction light travels (float64, as the passes get it)."""
    from app.scene import light_direction, particles_at

    particles = particles_at(scene, settings)
    return {"position": particles.position, "radius": particles.radius, "alpha": particles.alpha,
            "light_dir": light_direction(scene, settings)}


def run(args) -> int:
    from app.fileio import atomic_write_bytes

    scene, settings = common_settings(args)
    arrays = export_particles(scene, settings)
    data = io.BytesIO()
    np.savez(data, **arrays)
    atomic_write_bytes(args.out, data.getvalue())
    return 0
