"""What one SSAO run computes (``SsaoParams``, from the settings or by hand) and the largest
image it accepts."""
from __future__ import annotations

from dataclasses import dataclass

from app.errors import GpuError
from app.ssao.kernel import Kernel

MAX_SIZE = (7680, 4320)


@dataclass(frozen=True)
class SsaoParams:
    """What one SSAO run computes; the pass builds it from the settings, the reference by hand."""

    interleave: int = 4
    path: str = "raster"
    radius_px: float = 128.0
    samples: int = 16
    intensity: float = 1.0
    blur: bool = False
    jitter_tile: int = 4
    reference: bool = False  # full-res, unjittered, ``samples`` may go to 256
    layer_fetch: str = "texture"  # interleaved compute: how the AO step reads the depth layers
    fused_interleave: bool = False  # interleaved compute: the AO step writes full-res AO (no STEP 3)

    @classmethod
    def from_settings(cls, s) -> "SsaoParams":
        return cls(int(s["ssao.interleave"]), s["ssao.path"], float(s["ssao.radius_px"]), int(s["ssao.samples"]),
                   float(s["ssao.intensity"]), bool(s["ssao.blur"]), int(s["ssao.jitter_tile"]),
                   layer_fetch=s["ssao.layer_fetch"], fused_interleave=bool(s["ssao.fused_interleave"]))

    @property
    def compute(self) -> bool:
        return self.path == "compute"

    @property
    def fused(self) -> bool:
        """Interleaved compute with the interleave folded into the AO step's stores."""
        return self.compute and self.interleave > 1 and self.fused_interleave

    @property
    def layer_buffer(self) -> bool:
        """The depth layers go through the storage buffer: interleaved compute with
        layer_fetch = buffer (the raster path and the full-res baseline read textures; the
        baseline's per-pixel jitter scatters a warp's loads, so it has nothing to coalesce)."""
        return self.compute and self.interleave > 1 and self.layer_fetch == "buffer"

    def kernel(self) -> Kernel:
        if self.reference:
            return Kernel.reference_kernel(self.radius_px, self.samples)
        return Kernel.for_mode(self.samples, self.radius_px, self.interleave, self.jitter_tile)


def check_size(size) -> None:
    w, h = size
    if w > MAX_SIZE[0] or h > MAX_SIZE[1]:
        raise GpuError(f"setting 'render.size' = {w}x{h} is too large for SSAO: expected at most "
                       f"{MAX_SIZE[0]}x{MAX_SIZE[1]}")
