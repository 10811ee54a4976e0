// psm.mode=moments (app/shadows/moments/technique.py): the bound on the fraction of the ray's
// optical depth in front of the receiver. 4 power moments: the Hamburger 4-moment bound in closed
// form, as in MBOIT's computeTransmittanceAtDepthFrom4PowerMoments (Muenstermann et al. 2018,
// its Algorithm 2); 8 power moments and the trigonometric moments: the general canonical
// representation of shadows/moments/canonical.glsl.
#include "gen/shadows/moments/sample_params.glsl"
// shadows/moments/variant.glsl is renamed to the variant's generated #defines (technique.py)
#include "shadows/moments/variant.glsl"
#include "gen/shadows/moments/constants.glsl"
#include "gen/shadows/moments/quantization.glsl"
#include "shadows/depth_map/fetch.glsl"
#include "shadows/moments/canonical.glsl"

// Fraction of the distribution with moments (1, b) in front of depth z: the canonical
// representation through z has support z and the two roots of a quadratic; the bound sums the
// weights of the roots before z and u_overestimation of z's own weight.
float moments_fraction_before(vec4 moments, float z) {
    // Cholesky factorization of the Hankel matrix of (1, b1, b2, b3, b4), biased. Moments outside
    // the moment space (float16 sums; the quantization transform's inverse amplifies their
    // rounding) leave it indefinite after u_bias: the bias is raised until it is positive definite,
    // at the last step to 1, the bias distribution itself (app/shadows/moments/reconstruction.py:
    // REBIAS_*). Before issue 36 the solve went on with a negative pivot, and its fraction, clamped
    // to 0, lit deep shadow fully.
    vec4 b;
    float l21d11, d11, l21, d22;
    for (int k = 0; k <= MOMENTS_REBIAS_STEPS; ++k) {
        float bias = k == 0 ? u_bias : (k == MOMENTS_REBIAS_STEPS ? 1.0
                   : min(max(u_bias, MOMENTS_REBIAS_FLOOR) * pow(MOMENTS_REBIAS_FACTOR, float(k)), 1.0));
        b = mix(moments, u_bias_vector[0], bias);
        l21d11 = b.z - b.x * b.y;
        d11 = b.y - b.x * b.x;
        l21 = l21d11 / d11;
        d22 = (b.w - b.y * b.y) - l21d11 * l21;
        if (d11 > 0.0 && d22 > 0.0) break;
    }
    // Solve B c = (1, z, z^2): the kernel polynomial c0 + c1 x + c2 x^2 has roots z1, z2.
    vec3 c = vec3(1.0, z, z * z);
    c.y -= b.x;
    c.z -= b.y + l21 * c.y;
    c.y /= d11;
    c.z /= d22;
    c.y -= l21 * c.z;
    c.x -= dot(c.yz, b.xy);
    float p = c.y / c.z;
    float q = c.x / c.z;
    float r = sqrt(max(p * p * 0.25 - q, 0.0));
    float z1 = -p * 0.5 - r;
    float z2 = -p * 0.5 + r;
    // Weights of the three support points through the interpolating polynomial (divided differences).
    float f0 = u_overestimation;
    float f1 = z1 < z ? 1.0 : 0.0;
    float f2 = z2 < z ? 1.0 : 0.0;
    float f01 = (f1 - f0) / (z1 - z);
    float f12 = (f2 - f1) / (z2 - z1);
    float f012 = (f12 - f01) / (z2 - z);
    // Newton form f0 + f01 (x - z) + f012 (x - z)(x - z1), expanded in powers of x.
    float a = f01 - f012 * z1;
    float p2 = f012;
    float p1 = a - f012 * z;
    float p0 = f0 - a * z;
    return p0 + dot(b.xy, vec2(p1, p2));
}

float particle_transmittance(vec3 world) {
    vec3 p;
    float c[MAP_MAX_TARGETS * 4];
    if (!map_lookup(world, u_targets, p, c)) return 1.0;
    float b0 = max(c[0], 0.0);
    if (p.z >= 1.0 || b0 < 1.0e-7) return exp(-b0);
#if MOMENTS_QUANTIZE
    vec4 b4 = u_dequantize * vec4(c[1], c[2], c[3], c[4]) + u_dequantize_offset * c[0];
    c[1] = b4.x; c[2] = b4.y; c[3] = b4.z; c[4] = b4.w;
#endif
#if MOMENTS_TRIG
    vec2 m[2 * MOMENTS_DIM - 1];  // the Toeplitz matrix reads m_0..m_n
    for (int j = 0; j < 2 * MOMENTS_DIM - 1; ++j) m[j] = vec2(0.0);
    m[0] = vec2(1.0, 0.0);
    for (int j = 1; j < MOMENTS_DIM; ++j) m[j] = (1.0 - u_bias) * vec2(c[2 * j - 1], c[2 * j]) / b0;
    float phi = MOMENTS_PHASE_SCALE * (2.0 * p.z - 1.0);
    float f = moments_canonical_fraction(m, vec2(cos(phi), sin(phi)), u_overestimation);
#elif MOMENTS_COUNT == 8
    vec2 m[2 * MOMENTS_DIM - 1];  // the Hankel matrix reads m_0..m_2n
    m[0] = vec2(1.0, 0.0);
    for (int j = 1; j <= 8; ++j) m[j] = vec2(mix(c[j] / b0, u_bias_vector[(j - 1) >> 2][(j - 1) & 3], u_bias), 0.0);
    float f = moments_canonical_fraction(m, vec2(2.0 * p.z - 1.0, 0.0), u_overestimation);
#else
    vec4 b = vec4(c[1], c[2], c[3], c[4]) / b0;
    float f = moments_fraction_before(b, 2.0 * p.z - 1.0);
#endif
    // A solve that still fails (a NaN: coincident roots) counts all of the optical depth in front,
    // the upper bound, never full light.
    return exp(-b0 * (isnan(f) ? 1.0 : clamp(f, 0.0, 1.0)));
}
