"""Write the particles and the light exactly as the renderer uses them (.npz: position, radius,
alpha, light_dir): the records the GPU simulation computed (app/particles/simulate.py), read back."""
from __future__ import annotations

import io

import numpy as np

from app.commands.common import add_common_arguments, check_out_suffix, common_settings


def add_arguments(p):
    add_common_arguments(p)
    p.add_argument("--out", required=True, help="output .npz: position (N,3), radius (N,), alpha (N,), light_dir (3,)")


def export_particles(ctx, scene, settings) -> dict:
    """The arrays written by the command: the particles at render.time as the GPU simulated them
    (float32, read back from particles.buffer) and the unit direction light travels (float64, as
    the passes get it)."""
    from app.gpu.programs import ShaderLibrary
    from app.particles.simulate import ParticleSimulation, read_records
    from app.scene import ParticleSystem, effective_emitters, light_direction

    system = ParticleSystem(effective_emitters(scene, settings))
    shaders = ShaderLibrary(ctx)
    simulation = ParticleSimulation(ctx, shaders)
    try:
        records = read_records(simulation.run(system, settings["render.time"]), system.count)
    finally:
        simulation.release()
        shaders.release()
    return {"position": records[:, 0:3].copy(), "radius": records[:, 3].copy(), "alpha": records[:, 7].copy(),
            "light_dir": light_direction(scene, settings)}


def run(args) -> int:
    from app.fileio import atomic_write_bytes
    from app.gpu.context import create_headless_context

    check_out_suffix(args.out, ".npz")
    scene, settings = common_settings(args)
    ctx = create_headless_context()
    try:
        arrays = export_particles(ctx, scene, settings)
    finally:
        ctx.release()
    data = io.BytesIO()
    np.savez(data, **arrays)
    atomic_write_bytes(args.out, data.getvalue())
    return 0
