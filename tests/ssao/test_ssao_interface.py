"""app/ssao/interface.py: the constants and the SsaoRun block reach GLSL as Python declares them.

The std140 offsets are written out by hand from the rules (GL 4.5 spec 7.6.2.2: scalars align
to 4, vec2 to 8, vec4 and mat4 columns to 16, array elements padded to 16); the GPU then reads
every field and every constant back through a compute shader that includes the generated files,
so a packing or generation fault shows as a wrong value, not as a shifted image.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from app.gpu.interface import BlockBuffer
from app.gpu.programs import ShaderLibrary
from app.ssao import interface
from app.ssao.interface import CONSTANTS, RUN_BLOCK, kernel_entries
from app.ssao.kernel import Kernel

SHADERS = Path(__file__).resolve().parents[2] / "shaders" / "ssao"

# field -> byte offset in std140, by hand: mat4 = 4 columns of 16 bytes at 0; then vec2/ivec2
# at multiples of 8; scalars at 4; the ivec4 array at the next multiple of 16.
STD140_OFFSETS = {
    "u_view": 0, "u_size": 64, "u_grid_size": 72, "u_inv_proj": 80, "u_grid": 88, "u_kernel_cells": 92,
    "u_samples": 96, "u_tile": 100, "u_radius_px": 104, "u_far": 108, "u_intensity": 112,
    "u_layer_pitch": 116, "u_layer_rows": 120, "u_layer_cell": 128,
}
STD140_SIZE = 128 + 4 * 16

INT_FIELDS = ["u_size.x", "u_size.y", "u_grid_size.x", "u_grid_size.y", "u_grid", "u_kernel_cells", "u_samples",
              "u_tile", "u_layer_pitch", "u_layer_rows"] + [f"u_layer_cell[{k // 4}][{k % 4}]" for k in range(16)]
FLOAT_FIELDS = [f"u_view[{c}][{r}]" for c in range(4) for r in range(4)] + [
    "u_inv_proj.x", "u_inv_proj.y", "u_radius_px", "u_far", "u_intensity"]


def test_block_offsets_follow_std140():
    assert {name: offset for name, (offset, *_) in RUN_BLOCK.layout.items()} == STD140_OFFSETS
    assert RUN_BLOCK.size == STD140_SIZE


def test_bindings_are_distinct_and_in_the_ssao_range():
    c = CONSTANTS.values
    units = [v for k, v in c.items() if k.startswith("SSAO_U_")]
    storage = [v for k, v in c.items() if k.startswith("SSAO_B_")]
    images = [v for k, v in c.items() if k.startswith("SSAO_I_")]
    assert len(set(units)) == len(units) == 6
    assert len(set(images)) == len(images) == 2
    assert len(set(storage)) == len(storage) == 2
    assert 0 <= c["SSAO_BLOCK_RUN"] <= 3  # uniform-block bindings 0..3 are SSAO's
    assert RUN_BLOCK.binding == c["SSAO_BLOCK_RUN"]
    assert c["SSAO_MAX_LAYERS"] >= 4 * 4 and c["SSAO_MAX_LAYERS"] % 4 == 0


def _readback_source() -> tuple[str, int]:
    ints = [*CONSTANTS.values, "int(gl_WorkGroupSize.x)", "int(gl_WorkGroupSize.y)", *INT_FIELDS]
    lines = ['#include "gen/ssao/constants.glsl"', '#include "gen/ssao/run_block.glsl"',
             "layout(local_size_x = SSAO_GROUP, local_size_y = SSAO_GROUP) in;",
             f"layout(std430, binding = 0) writeonly buffer Out {{ int ints[{len(ints)}]; float floats[{len(FLOAT_FIELDS)}]; }};",
             "void main() {", "    if (gl_LocalInvocationIndex != 0u) return;"]
    lines += [f"    ints[{i}] = int({e});" for i, e in enumerate(ints)]
    lines += [f"    floats[{i}] = {e};" for i, e in enumerate(FLOAT_FIELDS)]
    return "\n".join(lines + ["}"]) + "\n", len(ints)


def test_constants_and_block_reach_glsl(ctx, tmp_path):
    source, n_ints = _readback_source()
    (tmp_path / "readback.comp").write_text(source)
    lib = ShaderLibrary(ctx, tmp_path)
    block = BlockBuffer(ctx, RUN_BLOCK)
    out = ctx.buffer(reserve=4 * (n_ints + len(FLOAT_FIELDS)))
    view = (np.arange(16, dtype=np.float32) * 0.25 - 1.5).reshape(4, 4)
    cells = np.arange(16, dtype=np.int32) * 3 + 1
    values = {"u_view": view, "u_size": (1921, 1081), "u_grid_size": (481, 271), "u_inv_proj": (0.75, -1.25),
              "u_grid": 4, "u_kernel_cells": 16, "u_samples": 24, "u_tile": 2, "u_radius_px": 96.5,
              "u_far": 250.0, "u_intensity": 1.5, "u_layer_pitch": 512, "u_layer_rows": 271,
              "u_layer_cell": cells.reshape(4, 4)}
    try:
        block.write(values)
        block.bind()
        out.bind_to_storage_buffer(0)
        lib.compute("readback.comp").program.run(1, 1, 1)
        data = out.read()
    finally:
        for o in (out, block, lib):
            o.release()
    ints = np.frombuffer(data, np.int32, n_ints)
    floats = np.frombuffer(data, np.float32, offset=4 * n_ints)
    expect_ints = [*CONSTANTS.values.values(), CONSTANTS["SSAO_GROUP"], CONSTANTS["SSAO_GROUP"],
                   1921, 1081, 481, 271, 4, 16, 24, 2, 512, 271, *cells]
    assert ints.tolist() == expect_ints
    # u_view[c][r] is column c: the numpy matrix's row c (row-vector layout, app/math3d.py)
    assert floats.tolist() == [*view.ravel().tolist(), 0.75, -1.25, 96.5, 250.0, 1.5]


def test_python_names_are_the_constants():
    assert (interface.GROUP, interface.MAX_LAYERS, interface.LAYER_PITCH_ALIGN) == (
        CONSTANTS["SSAO_GROUP"], CONSTANTS["SSAO_MAX_LAYERS"], CONSTANTS["SSAO_LAYER_PITCH_ALIGN"])
    assert (interface.U_DEPTH, interface.U_NORMAL, interface.U_DEPTH_LAYERS, interface.U_AO_LAYERS,
            interface.U_AO_IN) == tuple(CONSTANTS[f"SSAO_U_{k}"] for k in ("DEPTH", "NORMAL", "DEPTH_LAYERS",
                                                                          "AO_LAYERS", "AO_IN"))
    assert (interface.I_OUT, interface.B_KERNEL, interface.B_DEPTH_LAYERS) == (
        CONSTANTS["SSAO_I_OUT"], CONSTANTS["SSAO_B_KERNEL"], CONSTANTS["SSAO_B_DEPTH_LAYERS"])


@pytest.mark.parametrize("path", sorted(p.name for p in SHADERS.glob("*.glsl")))
def test_shaders_take_bindings_and_sizes_from_the_constants(path):
    """No binding, work-group size or uniform array length of shaders/ssao/ is a literal."""
    text = (SHADERS / path).read_text()
    assert not re.search(r"binding\s*=\s*\d", text)
    assert not re.search(r"local_size_[xyz]\s*=\s*\d", text)
    assert not re.search(r"uniform\s+\w+\s+\w+\s*\[\s*\d+\s*\]", text)


def test_real_programs_bind_what_python_binds(ctx):
    lib = ShaderLibrary(ctx)
    try:
        p = lib.compute("ssao/ao_main.glsl", {"SSAO_COMPUTE": 1, "SSAO_INTERLEAVED": 0, "SSAO_LAYER_BUFFER": 0}).program
        assert p["u_normal"].value == interface.U_NORMAL
        assert p["u_depth"].value == interface.U_DEPTH
        assert p["SsaoRun"].binding == RUN_BLOCK.binding
        assert p["SsaoKernel"].binding == interface.B_KERNEL
        blur = lib.program("common/fullscreen.vert", "ssao/blur.glsl", defines={"SSAO_COMPUTE": 0, "SSAO_BLUR_DIR_X": 1, "SSAO_BLUR_DIR_Y": 0}).program
        assert (blur["u_ao_in"].value, blur["u_depth"].value) == (interface.U_AO_IN, interface.U_DEPTH)
    finally:
        lib.release()


@pytest.mark.parametrize("kernel", [Kernel.for_mode(12, 40.0, 4), Kernel.for_mode(32, 128.0, 1, 2),
                                    Kernel.reference_kernel(32.0, 256)])
def test_kernel_entries_are_the_offset_table_sample_major(kernel):
    table = kernel.offset_table()  # (cells, samples, 2)
    entries = kernel_entries(kernel)
    assert entries.shape == (kernel.samples, len(kernel.cells), 4) and entries.dtype == np.int32
    for cell in range(len(kernel.cells)):
        for i in range(kernel.samples):
            assert tuple(entries[i, cell, :2]) == tuple(table[cell, i])
            assert tuple(entries[i, cell, 2:].view(np.float32)) == tuple(table[cell, i].astype(np.float32))
