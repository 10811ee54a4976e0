"""The GL limits psmlab's compute dispatches and programs must fit, written down once, and the
two helpers that keep every dispatch inside them.

The table is what every conforming OpenGL 4.5 driver guarantees: the specification's minimum
maximums. A dispatch or program within it runs on any driver, NVIDIA's included, whatever that
driver reports above them. It matters because llvmpipe, where the tests run, allows more than the
minimum where NVIDIA may not (32 image uniforms in a compute shader on 192 image units, where the
minimum is 8 on 8), and llvmpipe runs what it is given, so a rendering test cannot show it. What
the GPU machine itself reports is recorded by docs/gpu-sweep.sh (machine.txt), not copied here.
tests/gpu/test_limits.py checks every dispatch at the schema's maxima, and every compute program
the app builds, against this table and against the running context.
"""
from __future__ import annotations

from app.gpu.glext import get_integer

# The OpenGL 4.5 core profile specification's state tables (chapter 23, "Implementation
# Dependent Compute Shader Limits" and the image and storage-block limits), as the Khronos
# conformance suite's limits test (VK-GL-CTS, its GL 4.5 column) also checks them.
GL_MINIMUM = {
    "GL_MAX_COMPUTE_WORK_GROUP_COUNT": (65535, 65535, 65535),
    "GL_MAX_COMPUTE_WORK_GROUP_SIZE": (1024, 1024, 64),
    "GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS": 1024,
    "GL_MAX_COMPUTE_SHARED_MEMORY_SIZE": 32768,
    "GL_MAX_COMPUTE_IMAGE_UNIFORMS": 8,
    "GL_MAX_IMAGE_UNITS": 8,
    "GL_MAX_COMPUTE_TEXTURE_IMAGE_UNITS": 16,
    "GL_MAX_COMPUTE_UNIFORM_BLOCKS": 14,
    "GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS": 8,
    "GL_MAX_SHADER_STORAGE_BLOCK_SIZE": 1 << 27,
    # texture units a vertex, geometry or fragment shader may sample (the compute one is above)
    "GL_MAX_VERTEX_TEXTURE_IMAGE_UNITS": 16,
    "GL_MAX_GEOMETRY_TEXTURE_IMAGE_UNITS": 16,
    "GL_MAX_TEXTURE_IMAGE_UNITS": 16,
}

MAX_GROUPS = GL_MINIMUM["GL_MAX_COMPUTE_WORK_GROUP_COUNT"][0]  # per dimension, on every driver


def grid(groups: int) -> tuple[int, int]:
    """(x, y) work groups, each at most MAX_GROUPS, covering ``groups`` (a 1-D range too long
    for one dimension: 16M particles over 256 threads are 62,500 groups, over 64 threads
    250,000). x * y may exceed ``groups``: the shader numbers its group
    gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x and skips those past the end."""
    groups = max(int(groups), 1)
    x = min(groups, MAX_GROUPS)
    return x, -(-groups // x)


def cover(extent, group) -> tuple:
    """Work groups of ``group`` invocations (or texels) per axis covering ``extent``: iDivUp
    per axis, at least one."""
    return tuple(max(-(-int(e) // int(g)), 1) for e, g in zip(extent, group))


# glGetIntegerv names of GL_MINIMUM's scalar limits (the work-group count and size are indexed,
# and moderngl's ctx.info has them).
_ENUMS = {"GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS": 0x90EB, "GL_MAX_COMPUTE_SHARED_MEMORY_SIZE": 0x8262,
          "GL_MAX_COMPUTE_IMAGE_UNIFORMS": 0x91BD, "GL_MAX_IMAGE_UNITS": 0x8F38,
          "GL_MAX_COMPUTE_TEXTURE_IMAGE_UNITS": 0x91BC, "GL_MAX_COMPUTE_UNIFORM_BLOCKS": 0x91BB,
          "GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS": 0x90DB, "GL_MAX_SHADER_STORAGE_BLOCK_SIZE": 0x90DE,
          "GL_MAX_VERTEX_TEXTURE_IMAGE_UNITS": 0x8B4C, "GL_MAX_GEOMETRY_TEXTURE_IMAGE_UNITS": 0x8C29,
          "GL_MAX_TEXTURE_IMAGE_UNITS": 0x8872}


def driver_limits(ctx) -> dict:
    """What the running driver reports for each of GL_MINIMUM's limits."""
    out = {k: tuple(ctx.info[k]) for k in ("GL_MAX_COMPUTE_WORK_GROUP_COUNT", "GL_MAX_COMPUTE_WORK_GROUP_SIZE")}
    return {**out, **{k: get_integer(ctx, e) for k, e in _ENUMS.items()}}


if __name__ == "__main__":  # python3 -m app.gpu.limits: the driver's limits beside GL's minimums
    from app.gpu.context import create_headless_context
    gl = create_headless_context()
    print(f"{gl.info['GL_RENDERER']} ({gl.info['GL_VERSION']})")
    for key, have in driver_limits(gl).items():
        print(f"{key}: {have} (GL 4.5 guarantees {GL_MINIMUM[key]})")
