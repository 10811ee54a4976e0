"""Sizes of the PSM's textures for one set of settings (the resource key of the technique), their
GPU memory, and the check that refuses a layout before anything is allocated."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.gpu.limits import cover
from app.shadows.psm.constants import EMPTY, OCCUPANCY_TILE, RAY_GROUP
from app.shadows.technique import check_budget


@dataclass(frozen=True)
class PsmLayout:
    resolution: int
    depth_slices: int
    format: str  # rgba8 | optical_depth
    coverage: bool
    keep_local: bool
    voxelize: str = "raster"  # raster | compute | binned
    coverage_tiles: int = 8  # mask tiles per side (the talk's 8x8), at most the resolution

    @classmethod
    def from_settings(cls, s) -> "PsmLayout":
        return cls(s["psm.resolution"], s["psm.depth"], s["psm.format"], s["psm.coverage"], s["psm.keep_local"],
                   s["psm.voxelize"], min(s["psm.coverage_tiles"], s["psm.resolution"]))

    @property
    def occupancy_size(self) -> tuple[int, int]:
        """(tiles per side, words per tile) of the compute path's occupancy bits (psm/splat.glsl)."""
        return max(self.resolution // OCCUPANCY_TILE, 1), -(-self.depth_slices // 32)

    @property
    def ray_groups(self) -> tuple[int, int]:
        """Work groups of RAY_GROUP^2 light rays covering the grid: propagate.comp's dispatch
        (x, y), and clear.comp's with one group per layer in z."""
        return cover((self.resolution, self.resolution), (RAY_GROUP, RAY_GROUP))

    @property
    def tile_texels(self) -> int:
        """PSM texels per coverage tile side (both are powers of two)."""
        return max(self.resolution // self.coverage_tiles, 1)

    @property
    def accumulate(self) -> bool:
        """Compute voxelization into the r32ui accumulator (psm/splat.glsl)."""
        return self.voxelize == "compute"

    @property
    def binned(self) -> bool:
        """Binned voxelization fused with propagation (app/shadows/psm/binned.py); its bins
        depend on the particles and are counted by the technique, not here."""
        return self.voxelize == "binned"

    @property
    def slice_layers(self) -> int:
        return max(self.depth_slices // 4, 1)

    @property
    def layers(self) -> int:
        # the raster path reserves a coverage layer (its mask viewport draws there); the compute
        # paths keep their masks in r32ui textures of their own
        return self.slice_layers + (1 if self.coverage and self.voxelize == "raster" else 0)

    @property
    def optical_depth(self) -> bool:
        return self.format == "optical_depth"

    @property
    def empty(self) -> float:
        """What a voxel of empty space holds (PSM_EMPTY of shaders/shadows/psm/encoding.glsl,
        both from app/shadows/psm/constants.py): optical depth 0, or transmittance 1."""
        return EMPTY[self.format]

    def empty_layer(self) -> bytes:
        """One layer of the PSM array, every texel empty, in the array's format (RGBA16F or RGBA8)."""
        shape = (self.resolution, self.resolution, 4)
        if self.optical_depth:
            return np.full(shape, self.empty, np.float16).tobytes()
        return np.full(shape, round(self.empty * 255), np.uint8).tobytes()

    @property
    def defines(self) -> dict:
        """The PSM shaders' defines for this layout (clear, voxelize, propagate, binned)."""
        return {"PSM_OPTICAL_DEPTH": int(self.optical_depth), "PSM_COVERAGE": int(self.coverage),
                "PSM_FROM_ACCUM": int(self.accumulate), "PSM_KEEP_LOCAL": int(self.keep_local)}

    @property
    def bytes_per_texel(self) -> int:
        return 8 if self.optical_depth else 4

    def memory_bytes(self) -> int:
        """GPU memory of every texture and buffer this layout allocates."""
        array = self.resolution * self.resolution * self.layers * self.bytes_per_texel
        total = array
        if self.keep_local:
            total += 2 * array if self.voxelize == "raster" else array  # the copy (and its staging buffer)
        if self.coverage:
            # the R8 debug copy (+ a pair of r32ui masks for the compute paths)
            total += self.coverage_tiles ** 2 * (1 if self.voxelize == "raster" else 9)
            if self.accumulate:
                w, words = self.occupancy_size
                total += 2 * w * w * words * 4  # the pair of occupancy arrays
        if self.accumulate:
            total += self.resolution * self.resolution * self.depth_slices * 4
        return total

    def describe(self) -> str:
        extra = ", psm.coverage" if self.coverage else ""
        extra += ", psm.keep_local" if self.keep_local else ""
        accum = (f" + {self.resolution}x{self.resolution}x{self.depth_slices} R32UI accumulator (psm.voxelize=compute)"
                 if self.accumulate else "")
        if self.binned:
            accum = " + bins (psm.voxelize=binned)"
        return (f"psm.resolution={self.resolution} x psm.depth={self.depth_slices} in psm.format={self.format}{extra} "
                f"({self.resolution}x{self.resolution}x{self.layers} {'RGBA16F' if self.optical_depth else 'RGBA8'} array{accum})")


def check_layout(ctx, layout: PsmLayout, budget_mb: int) -> None:
    """Refuse a layout over the memory budget or the GPU's limits, before anything is allocated."""
    layers = layout.depth_slices if layout.accumulate else layout.layers
    check_budget(ctx, layout.memory_bytes(), layout.describe(), budget_mb, layout.resolution, layers, layout.depth_slices)
