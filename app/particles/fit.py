"""The PSM volume fit on the GPU (issue 12, item 2): one thread (shaders/particles/fit.comp)
turns the frame's bounds (app/particles/bounds.py) into the volume by the rules of
app/shadows/psm/volume.py's ``fit_particles`` (MIN_EXTENT, RELATIVE_MIN_EXTENT, the empty
case, the rounding slack) and writes the PsmVolume block's std140 bytes
(app/shadows/psm/constants.py VOLUME, uniform-block binding 9) into a buffer that the
voxelizations and the sampling bind as that block. No readback in a frame.

The CPU ``fit_particles`` stays the float64 reference. Who needs the volume on the CPU (tests,
debug tools) reads frame['psm.volume'], a ``FittedVolume`` that reads the block back the first
time one of its attributes is asked for, never in the frame.
"""
from __future__ import annotations

import numpy as np

from app.gpu.interface import GlslConstants, bind_uniform_block
from app.gpu.uniforms import write_uniform
from app.particles.bindings import CONSTANTS as BINDINGS
from app.shadows.psm.constants import VOLUME
from app.shadows.psm.volume import EMPTY_HALF_EXTENT, MIN_EXTENT, RELATIVE_MIN_EXTENT, PsmVolume, volume_to_world

# The GPU's dot products may round differently from numpy's (fused multiply-adds, the float32
# basis): twice the CPU fit's 4 ulps of max |coordinate| + r, still far below a texel.
FIT_SLACK_ULPS = 8.0

FIT_CONSTANTS = GlslConstants("particles/fit.glsl", {
    "FIT_MIN_EXTENT": MIN_EXTENT,
    "FIT_RELATIVE_MIN_EXTENT": RELATIVE_MIN_EXTENT,
    "FIT_EMPTY_HALF_EXTENT": EMPTY_HALF_EXTENT,
    "FIT_SLACK": FIT_SLACK_ULPS * float(np.finfo(np.float32).eps),
    # float offsets of the PsmVolume block's fields in its std140 bytes
    **{f"VOLUME_{name.removeprefix('u_').upper()}": VOLUME.layout[name][0] // 4 for name, _ in VOLUME.fields},
}, doc="app/particles/fit.py")


def _field(data: bytes, name: str) -> np.ndarray:
    offset, base, _, _ = VOLUME.layout[name]
    n = 16 if base == "mat4" else 3
    return np.frombuffer(data, np.float32, count=n, offset=offset)


class GpuVolumeFit:
    """The buffer the fit writes, bound as the PsmVolume block; ``serial`` counts the fits."""

    def __init__(self, ctx, shaders):
        self.ctx = ctx
        self.shaders = shaders
        self.buffer = ctx.buffer(reserve=VOLUME.size)
        self.serial = 0

    def fit(self, bounds, basis) -> None:
        ctx = self.ctx
        program = self.shaders.compute("particles/fit.comp").program
        bounds.bind()
        self.buffer.bind_to_storage_buffer(BINDINGS["PARTICLES_VOLUME"])
        b = np.asarray(basis, np.float32)
        for name, axis in zip(("u_right", "u_up", "u_forward"), b):
            write_uniform(program, name, axis)
        write_uniform(program, "u_empty", int(bounds.count == 0))
        program.run(1, 1, 1)
        # Read as the PsmVolume uniform block; read_volume() (glGetBufferSubData) through the
        # buffer-update path.
        ctx.memory_barrier(ctx.UNIFORM_BARRIER_BIT | ctx.SHADER_STORAGE_BARRIER_BIT | ctx.BUFFER_UPDATE_BARRIER_BIT)
        self.serial += 1

    def bind(self) -> None:
        bind_uniform_block(self.buffer, VOLUME.binding)

    def read_volume(self, basis) -> PsmVolume:
        """The last fit as a PsmVolume (a readback that waits for the GPU)."""
        data = self.buffer.read()
        lo = _field(data, "u_volume_lo").astype(np.float64)
        extent = _field(data, "u_volume_extent").astype(np.float64)
        basis = np.array(basis, np.float64)
        return PsmVolume(_field(data, "u_world_to_volume").reshape(4, 4).copy(), volume_to_world(basis, lo, extent),
                         basis, lo, extent)

    def release(self) -> None:
        self.buffer.release()


class FittedVolume:
    """frame['psm.volume'] of a GPU fit: a PsmVolume read back on first use of an attribute
    (``basis`` is the frame's, known without one). Valid until the technique's next fit, as
    the frame's particle arrays are until the next render; a later read is refused."""

    def __init__(self, fit: GpuVolumeFit, basis):
        self._fit = fit
        self._serial = fit.serial
        self._volume = None
        self.basis = np.array(basis, np.float64)

    def resolve(self) -> PsmVolume:
        if self._volume is None:
            if self._fit.serial != self._serial:
                raise RuntimeError("psm.volume of an earlier frame was read after a later frame's fit: "
                                   "read it before rendering the next frame")
            self._volume = self._fit.read_volume(self.basis)
        return self._volume

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.resolve(), name)
