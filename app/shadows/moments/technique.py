"""psm.mode=moments: moment-based transmittance maps (Peters et al., "Moment-based methods for
real-time shadows", I3D 2016; Muenstermann et al., "Moment-Based Order-Independent
Transparency", 2018): 4 or 8 power or trigonometric moments (moments.count, moments.basis).

Per light-space texel, the optical depth along the light ray as a distribution over depth:
b_0 = sum tau_i and ``moments.count`` moments of the particles' depths weighted by their
optical depth (particle i a light-facing disc at its centre's depth, tau_i = -ln(1 - alpha_i *
falloff), as the PSM voxelizes it): power moments of z = 2 depth - 1, or trigonometric moments
(2 or 4 complex ones) of the depth on the circle outside MBOIT's wrapping zone. count + 1 values
a texel, added by each particle (app/shadows/depth_map.py: the raster splat, additive float
blending, step psm.moments). A receiver reads the bound on the fraction F of b_0 in front of it
from the canonical representation through its depth (app/shadows/moments/reconstruction.py, the
float64 reference, says how; moments.bias pulls the normalized moments towards a fixed
distribution's so the bound stays defined, moments.overestimation interpolates between the lower
bound, 0, which leaks light, and the upper bound, 1), T = exp(-b_0 F). Beyond the volume
T = exp(-b_0) exactly; in front, 1. 4 power moments use MBOIT's closed form
(computeTransmittanceAtDepthFrom4PowerMoments); the others the general form of
shaders/shadows/moments/canonical.glsl. 8 moments resolve 4 layers on a ray exactly where 4
resolve 2 (assets/scenes/layers.toml: tests/shadows/moments/test_moments_variants.py measures
the leak of both).

moments.precision: float32 or float16 (half the memory, summed by the blend unit in half
precision). moments.quantize (4 power moments): the stored moments go through Peters & Klein's
optimal quantization transform for 16-bit storage (MSM, 2015, eq. 5), inverted on read. Measured
(tests/shadows/moments/test_moments_variants.py): exact in float32, but in float16 additive
storage about 7x further from float64 than plain moments: the transform is made for fixed-point
storage of normalized moments (uniform rounding; MBOIT's 16-bit path normalizes in a rasterizer-
ordered view), while each float16 blend rounds relative to the running sum and the inverse
(entries up to ~80) amplifies that (a numpy simulation of fixed-point unorm16 additive sums, not
kept in the repo, was no better than plain float16). So it stays off by default; the bench measures it. The biases
measured for each variant and precision: moments.bias's schema entry (app/settings.py).

GLSL: shaders/shadows/moments/ (contribution.glsl for the splat, sample.glsl the entry,
canonical.glsl the general reconstruction); the variant (basis, count, quantization) is a
generated include, gen/shadows/moments/variant_<...>.glsl, that the binding renames
shadows/moments/variant.glsl to, for the splat and every consumer. Blocks: MomentsSample
(binding 13; 14 is the moments' and unused), MomentsQuantization (binding 22; 23 reserved).
Frame output: moments.map (the first target; DepthMap.read_channels reads every channel back).
"""
from __future__ import annotations

import numpy as np

from app.frame import Frame
from app.gpu.interface import BlockBuffer, GlslConstants, UniformBlock
from app.shadows.depth_map import DepthMapBinding, DepthMapTechnique
from app.shadows.moments.reconstruction import (POWER_BIAS, REBIAS_FACTOR, REBIAS_FLOOR, REBIAS_STEPS, WRAPPING_ZONE,
                                                channel_count, quantization_matrices)
from app.shadows.technique import register

DTYPES = {"float32": "f4", "float16": "f2"}
VARIANT_INCLUDE = "shadows/moments/variant.glsl"
CONSTANTS = GlslConstants("shadows/moments/constants.glsl", {
    "MOMENTS_PHASE_SCALE": float(np.pi - 0.5 * WRAPPING_ZONE),  # phi = scale (2 depth - 1)
    "MOMENTS_REBIAS_FACTOR": REBIAS_FACTOR,  # reconstruction.py: the bias raised where the moments are invalid
    "MOMENTS_REBIAS_STEPS": REBIAS_STEPS,
    "MOMENTS_REBIAS_FLOOR": REBIAS_FLOOR,
}, doc="app/shadows/moments/technique.py (reconstruction.py: trig_phase)")
# Every (basis, count, quantize) the settings allow, as #defines in a generated include.
VARIANTS = {(basis, count, quantize): GlslConstants(f"shadows/moments/variant_{basis}{count}{'_q' if quantize else ''}.glsl", {
    "MOMENTS_TRIG": int(basis == "trigonometric"), "MOMENTS_COUNT": count, "MOMENTS_QUANTIZE": int(quantize),
}, doc="app/shadows/moments/technique.py") for basis in ("power", "trigonometric") for count in (4, 8)
    for quantize in (False, True) if not quantize or (basis, count) == ("power", 4)}
SAMPLE = UniformBlock("shadows/moments/sample_params.glsl", "MomentsSample", binding=13, fields=(
    ("u_bias_vector", "vec4[2]"),   # the power moments the bias pulls towards (reconstruction.POWER_BIAS)
    ("u_bias", "float"),            # moments.bias
    ("u_overestimation", "float"),  # moments.overestimation
    ("u_targets", "int"),           # colour targets holding the count + 1 channels
))
QUANTIZATION = UniformBlock("shadows/moments/quantization.glsl", "MomentsQuantization", binding=22, fields=(
    # stored (s_1..s_4) = u_quantize (b_1..b_4) + u_quantize_offset b_0, and back (b_0 = s_0)
    ("u_quantize", "mat4"),
    ("u_quantize_offset", "vec4"),
    ("u_dequantize", "mat4"),
    ("u_dequantize_offset", "vec4"),
))


def quantization_values() -> dict:
    """The MomentsQuantization block from reconstruction.quantization_matrices (GLSL's mat4 is
    column-major: the transposes' bytes)."""
    q, qi = quantization_matrices()
    return {"u_quantize": np.asarray(q[1:, 1:].T, np.float32), "u_quantize_offset": q[1:, 0],
            "u_dequantize": np.asarray(qi[1:, 1:].T, np.float32), "u_dequantize_offset": qi[1:, 0]}


def variant(settings) -> tuple:
    """(basis, count, quantize) of the settings. The quantization transform is defined for 4 power
    moments only; elsewhere moments.quantize changes nothing (as its schema entry says), so that
    every combination of the settings renders."""
    basis, count = settings["moments.basis"], settings["moments.count"]
    return basis, count, bool(settings["moments.quantize"]) and (basis, count) == ("power", 4)


@register
class MomentsTechnique(DepthMapTechnique):
    mode = "moments"
    settings_group = "moments"  # and psm.memory_budget_mb, which every technique answers to
    settings_keys = ("moments.basis", "moments.count", "moments.precision", "moments.quantize", "moments.bias",
                     "moments.overestimation", "moments.resolution")
    sized_by = ("moments.resolution",)
    writes = ("psm.volume", "moments.map")
    debug_views = ("moments.moments", "receivers.transmittance")
    contribution = "shadows/moments/contribution.glsl"
    glsl = "shadows/moments/sample.glsl"
    sample_block = SAMPLE

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.quantization = BlockBuffer(ctx, QUANTIZATION)
        self.quantization.write(quantization_values())

    @classmethod
    def map_shape(cls, settings) -> tuple[int, int, str]:
        return (settings["moments.resolution"], channel_count(settings["moments.count"]),
                DTYPES[settings["moments.precision"]])

    def build(self, frame: Frame) -> DepthMapBinding:
        s = frame.settings
        key = variant(s)
        basis, count, _ = key
        bias_vector = list(POWER_BIAS[count]) + [0.0] * (8 - count) if basis == "power" else [0.0] * 8
        return self.splat(frame, {},
                          {"u_bias_vector": np.reshape(bias_vector, (2, 4)), "u_bias": float(s["moments.bias"]),
                           "u_overestimation": float(s["moments.overestimation"])},
                          includes={VARIANT_INCLUDE: f"gen/{VARIANTS[key].path}"}, blocks=(self.quantization,))

    def release(self):
        super().release()
        self.quantization.release()
