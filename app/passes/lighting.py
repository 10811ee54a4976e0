"""The sun's parameters, shared by every pass that lights something (composite, particles):
one std140 block written once per frame by the shadow-map pass, which owns the light's clip
matrix, and bound by each reader before it draws."""
from __future__ import annotations

from app.gpu.interface import BlockBuffer, UniformBlock

# Uniform-block binding points: SSAO uses 0..3, the scene 8; every other block's binding is in its
# UniformBlock(...) declaration (docs/architecture.md lists them; tests/gpu check they do not collide).
LIGHT_BLOCK = UniformBlock("scene/light.glsl", "SceneLight", binding=8, fields=(
    ("u_shadow_matrix", "mat4"),   # world -> light clip of the opaque shadow map
    ("u_light_dir", "vec3"),       # the way light travels, unit
    ("u_light_intensity", "float"),
    ("u_light_color", "vec3"),
    ("u_ambient", "float"),
    ("u_shadow_bias", "float"),    # normal offset of the shadow-map lookup, world units
))


class LightBlock(BlockBuffer):
    def __init__(self, ctx):
        super().__init__(ctx, LIGHT_BLOCK)

    def update(self, frame, shadow_matrix) -> None:
        s = frame.settings
        self.write({"u_shadow_matrix": shadow_matrix, "u_light_dir": frame.light_dir,
                    "u_light_intensity": s["light.intensity"], "u_light_color": frame.scene.light.color,
                    "u_ambient": s["light.ambient"], "u_shadow_bias": shadow_bias(frame)})


def shadow_bias(frame) -> float:
    """Normal-offset bias of about one shadow-map texel in world units."""
    lo, hi = frame.scene.receiver_bounds()
    extent = float(max(hi - lo)) or 1.0
    return 1.5 * extent / frame.settings["render.shadow_map_size"]
