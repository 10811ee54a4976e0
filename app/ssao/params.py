"""What one SSAO run computes (``SsaoParams``, from the settings or by hand) and the largest
image it accepts."""
from __future__ import annotations

from dataclasses import dataclass

from app.errors import GpuError
from app.ssao.kernel import Kernel

MAX_SIZE = (7680, 4320)

# What ssao.group_shape = auto and ssao.sample_order = auto pick per interleave factor. These are
# today's shapes (8x8, the spiral), not measured choices: the H100 run of `psmlab bench --suite
# ssao` sweeps every shape and order per factor (tables.md, "AO step by work-group shape and
# sample order") and these change to its fastest only from that run (issue 14 item 2).
TUNED_GROUP_SHAPE = {1: (8, 8), 2: (8, 8), 4: (8, 8)}
TUNED_SAMPLE_ORDER = {1: "spiral", 2: "spiral", 4: "spiral"}


def parse_group_shape(text: str) -> tuple[int, int]:
    """ssao.group_shape "WxH" -> (W, H) invocations."""
    w, h = (int(v) for v in text.split("x"))
    return w, h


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
    normal_fetch: str = "layers"  # interleaved: normals from layers deinterleaved with the depth (RGBA16F, or
    # "layers_oct": 32-bit octahedral), or "full"
    group_shape: str = "auto"  # compute AO step's work group "WxH", or auto (TUNED_GROUP_SHAPE)
    sample_order: str = "auto"  # the table's sample order, or auto (TUNED_SAMPLE_ORDER)

    @classmethod
    def from_settings(cls, s) -> "SsaoParams":
        return cls(int(s["ssao.interleave"]), s["ssao.path"], float(s["ssao.radius_px"]), int(s["ssao.samples"]),
                   float(s["ssao.intensity"]), bool(s["ssao.blur"]), int(s["ssao.jitter_tile"]),
                   layer_fetch=s["ssao.layer_fetch"], fused_interleave=bool(s["ssao.fused_interleave"]),
                   normal_fetch=s["ssao.normal_fetch"], group_shape=s["ssao.group_shape"],
                   sample_order=s["ssao.sample_order"])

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

    @property
    def layer_normals(self) -> bool:
        """Interleaved with normal_fetch = layers or layers_oct: the deinterleave also writes
        normal layers and the AO step reads its normal from its own layer (nothing full-res)."""
        return self.interleave > 1 and self.normal_fetch in ("layers", "layers_oct")

    @property
    def packed_normals(self) -> bool:
        """The normal layers are 32-bit octahedral (R32UI) rather than RGBA16F."""
        return self.layer_normals and self.normal_fetch == "layers_oct"

    @property
    def ao_group(self) -> tuple[int, int]:
        """The compute AO step's work-group shape (invocations x, y)."""
        if self.group_shape == "auto":
            return TUNED_GROUP_SHAPE[self.interleave]
        return parse_group_shape(self.group_shape)

    @property
    def order(self) -> str:
        if self.reference:
            return "spiral"
        return TUNED_SAMPLE_ORDER[self.interleave] if self.sample_order == "auto" else self.sample_order

    def kernel(self) -> Kernel:
        if self.reference:
            return Kernel.reference_kernel(self.radius_px, self.samples)
        return Kernel.for_mode(self.samples, self.radius_px, self.interleave, self.jitter_tile, self.order)


def sample_orders(sample_order: str) -> dict[int, str]:
    """{interleave: the table's sample order} of an ssao.sample_order value (auto: per factor)."""
    return {n: SsaoParams(interleave=n, sample_order=sample_order).order for n in TUNED_SAMPLE_ORDER}


def check_size(size) -> None:
    w, h = size
    if w > MAX_SIZE[0] or h > MAX_SIZE[1]:
        raise GpuError(f"setting 'render.size' = {w}x{h} is too large for SSAO: expected at most "
                       f"{MAX_SIZE[0]}x{MAX_SIZE[1]}")
