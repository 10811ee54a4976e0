"""psm.mode=fom: Fourier Opacity Mapping (Jansen & Bavoil, I3D 2010; the talk's authors).

Per light-space texel, the optical-depth density along the light ray, sigma(z) = sum_i tau_i
delta(z - z_i) (particle i a light-facing disc at its centre's depth z_i, tau_i = -ln(1 - alpha_i
* falloff), as the PSM voxelizes it), as a Fourier series truncated at fom.coefficients = K
terms: 2K + 1 values a texel, A = sum tau_i, C_k = sum tau_i cos(2 pi k z_i), S_k = sum tau_i
sin(2 pi k z_i). Each particle adds its terms (app/shadows/depth_map.py: the raster splat,
additive float blending, step psm.fom). Depth is mapped into [FOM_DEPTH_MARGIN, 1 -
FOM_DEPTH_MARGIN] of the series' period so that particles at the volume's near and far ends do
not wrap onto each other. A receiver at depth d reads the integral of the series up to d:

  tau(d) = A d + sum_k sigma_k (2 C_k sin(2 pi k d) + 2 S_k (1 - cos(2 pi k d))) / (2 pi k)

clamped to [0, A] (the truncated series rings: negative density, tau that decreases), T =
exp(-tau). sigma_k are fom.window's factors (none, hanning, lanczos): they damp the ringing at
the price of a blurrier step. Beyond the volume T = exp(-A) exactly; in front of it, 1.

GLSL: shaders/shadows/fom/ (contribution.glsl for the splat, sample.glsl the entry). Blocks:
FomSample (binding 11); binding 12 is FOM's and unused. Frame output: fom.map (the first coefficient target: A, C_1, S_1, C_2; DepthMap.read_channels reads every channel back).
"""
from __future__ import annotations

import math

import numpy as np

from app.frame import Frame
from app.gpu.interface import GlslConstants, UniformBlock
from app.shadows.depth_map import DepthMapBinding, DepthMapTechnique
from app.shadows.technique import register

MAX_TERMS = 8
DEPTH_MARGIN = 0.1
CONSTANTS = GlslConstants("shadows/fom/constants.glsl", {
    "FOM_MAX_TERMS": MAX_TERMS,
    "FOM_DEPTH_MARGIN": DEPTH_MARGIN,  # depth z in [0, 1] -> margin + z (1 - 2 margin) in the period
    "FOM_TWO_PI": 2.0 * math.pi,
}, doc="app/shadows/fom/technique.py")
SAMPLE = UniformBlock("shadows/fom/sample_params.glsl", "FomSample", binding=11, fields=(
    ("u_sigma", "vec4[2]"),   # window factor sigma_k of term k = 1..8 at [(k-1) / 4][(k-1) % 4]
    ("u_terms", "int"),       # K
    ("u_targets", "int"),     # colour targets holding the 2K + 1 channels
))


def window_factors(kind: str, terms: int) -> list[float]:
    """sigma_k, k = 1..terms, that damp a truncated Fourier series' ringing: none (1), hanning
    (0.5 (1 + cos(pi k / (K + 1))), the paper's choice) or lanczos (sinc(k / (K + 1)))."""
    out = []
    for k in range(1, terms + 1):
        x = k / (terms + 1)
        if kind == "hanning":
            out.append(0.5 * (1.0 + math.cos(math.pi * x)))
        elif kind == "lanczos":
            out.append(math.sin(math.pi * x) / (math.pi * x))
        elif kind == "none":
            out.append(1.0)
        else:
            raise ValueError(f"fom.window={kind!r}: expected none, hanning or lanczos")
    return out


@register
class FomTechnique(DepthMapTechnique):
    mode = "fom"
    settings_group = "fom"  # and psm.memory_budget_mb, which every technique answers to
    settings_keys = ("fom.coefficients", "fom.window", "fom.resolution")
    sized_by = ("fom.resolution",)
    writes = ("psm.volume", "fom.map")
    debug_views = ("fom.coefficients", "receivers.transmittance")
    contribution = "shadows/fom/contribution.glsl"
    glsl = "shadows/fom/sample.glsl"
    sample_block = SAMPLE

    @classmethod
    def map_shape(cls, settings) -> tuple[int, int, str]:
        return settings["fom.resolution"], 2 * settings["fom.coefficients"] + 1, "f4"

    def build(self, frame: Frame) -> DepthMapBinding:
        s = frame.settings
        terms = s["fom.coefficients"]
        sigma = window_factors(s["fom.window"], terms) + [0.0] * (MAX_TERMS - terms)
        return self.splat(frame, {"FOM_TERMS": terms},
                          {"u_sigma": np.reshape(sigma, (2, 4)), "u_terms": terms})
