"""psm.mode=moments: moment-based transmittance maps (Peters et al., "Moment-based methods for
real-time shadows", I3D 2016; Muenstermann et al., "Moment-Based Order-Independent
Transparency", 2018), with 4 power moments.

Per light-space texel, the optical depth along the light ray as a distribution over depth:
b_0 = sum tau_i and b_j = sum tau_i z_i^j (j = 1..4), z_i = 2 depth_i - 1 in [-1, 1] (particle
i a light-facing disc at its centre's depth, tau_i = -ln(1 - alpha_i * falloff), as the PSM
voxelizes it): 5 values a texel, added by each particle (app/shadows/depth_map.py: the raster
splat, additive float blending, step psm.moments). A receiver at depth z reads the Hamburger
4-moment bound on the fraction F(z) of b_0 in front of it (MBOIT's
computeTransmittanceAtDepthFrom4PowerMoments: the normalized moments are biased towards
(0, 0.375, 0, 0.375) by moments.bias so the Hankel matrix stays positive definite, and
moments.overestimation interpolates between the lower bound, 0, which leaks light, and the
upper bound, 1), T = exp(-b_0 F(z)). Beyond the volume T = exp(-b_0) exactly; in front, 1.

moments.precision: float32 (RGBA32F + R32F) or float16 (RGBA16F + R16F, half the memory;
plain power moments, summed by the blend unit in half precision; it needs a larger bias: 5e-5
against float32's 5e-7 in this project's accuracy runs, values of the order MBOIT tabulates;
MBOIT's optimized quantization transform of the moments is not implemented).

GLSL: shaders/shadows/moments/ (contribution.glsl for the splat, sample.glsl the entry).
Blocks: MomentsSample (binding 13); binding 14 is the moments' and unused. Frame output:
moments.map (the first target: b_0..b_3; DepthMap.read_channels reads every channel back).
"""
from __future__ import annotations

from app.frame import Frame
from app.gpu.interface import UniformBlock
from app.shadows.depth_map import DepthMapBinding, DepthMapTechnique
from app.shadows.technique import register

CHANNELS = 5  # b_0 and 4 power moments
DTYPES = {"float32": "f4", "float16": "f2"}
SAMPLE = UniformBlock("shadows/moments/sample_params.glsl", "MomentsSample", binding=13, fields=(
    ("u_ps_matrix", "mat4"),        # world -> volume coordinates, [0, 1]^3 inside
    ("u_bias", "float"),            # moments.bias
    ("u_overestimation", "float"),  # moments.overestimation
    ("u_targets", "int"),           # colour targets holding the 5 channels
))


@register
class MomentsTechnique(DepthMapTechnique):
    mode = "moments"
    settings_group = "moments"  # and psm.memory_budget_mb, which every technique answers to
    settings_keys = ("moments.precision", "moments.bias", "moments.overestimation", "moments.resolution")
    writes = ("psm.volume", "moments.map")
    debug_views = ("moments.moments", "receivers.transmittance")
    contribution = "shadows/moments/contribution.glsl"
    glsl = "shadows/moments/sample.glsl"
    sample_block = SAMPLE

    def build(self, frame: Frame) -> DepthMapBinding:
        s = frame.settings
        return self.splat(frame, s["moments.resolution"], CHANNELS, DTYPES[s["moments.precision"]], {},
                          {"u_bias": float(s["moments.bias"]), "u_overestimation": float(s["moments.overestimation"])})
