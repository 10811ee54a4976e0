"""psm.voxelize=raster, the talk's STEPS 1-2: clear every voxel to "no shadow" (a compute
imageStore or a framebuffer clear, psm.clear), then the geometry-shader splat of every particle
into its slice (app/shadows/raster_splat.py), with psm.coverage the mask in a second viewport;
with psm.keep_local a copy of the local values for the debug views."""
from __future__ import annotations

from app.shadows.psm.constants import CONSTANTS


def clear(technique, frame, defines: dict) -> None:
    t, layout, ctx = technique, technique.layout, technique.ctx
    if frame.settings["psm.clear"] == "raster":
        # The last propagation (the previous frame's, or a compute or binned voxelization's)
        # stored to the PSM as an image: this clear and the blended splat on top of it are
        # framebuffer accesses, ordered after those stores by this bit only.
        ctx.memory_barrier(ctx.FRAMEBUFFER_BARRIER_BIT)
        t.fbo.use()
        t.fbo.clear(*(layout.empty,) * 4)
        return
    program = t.shaders.compute("shadows/psm/clear.comp", defines=defines).program
    t.psm.bind_to_image(CONSTANTS["PSM_IMAGE_PSM"], read=False, write=True)
    program.run(*layout.ray_groups, layout.layers)
    ctx.memory_barrier(ctx.FRAMEBUFFER_BARRIER_BIT | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT)


def voxelize(technique, frame, volume_block) -> None:
    t, layout = technique, technique.layout
    t.fbo.use()
    n, tiles = layout.resolution, layout.coverage_tiles
    t.splat.draw(frame, volume_block, optical_depth=layout.optical_depth, coverage=layout.coverage,
                 depth_slices=layout.depth_slices, mask_layer=layout.slice_layers, coverage_tiles=tiles,
                 viewports=[(0, 0, tiles, tiles), (0, 0, n, n)] if layout.coverage else None, resolution=n)


def copy_local(technique) -> None:
    technique.psm.read_into(technique.local_buffer)
    technique.local.write(technique.local_buffer)
