"""The moment-based transmittance maps' math in numpy float64: the reference the GLSL
(shaders/shadows/moments/) is tested against, for every variant of psm.mode=moments.

Moments of optical depth over depth d in [0, 1] (particle i: optical depth tau_i at depth d_i):
  power          z = 2 d - 1 in [-1, 1];   b_j = sum tau_i z_i^j, j = 0..count (count 4 or 8)
  trigonometric  phi = (pi - g / 2)(2 d - 1), g = WRAPPING_ZONE (Muenstermann et al. 2018: the
                 depths fill the circle but for an empty "wrapping zone" of angle g around
                 phi = +-pi); c_j = sum tau_i exp(i j phi_i), j = 0..count / 2 (2 or 4 complex
                 moments: count real values besides c_0 = b_0)

Reconstruction (the bounds of Peters et al. 2016 and MBOIT, generalized from 4 moments to any
count): the normalized moments (divided by b_0) are pulled towards those of a fixed distribution
by ``bias`` so that their Hankel (power) or Toeplitz (trigonometric) matrix M is positive
definite. Among the distributions with those moments, the canonical representation through the
receiver's point x_0 (z, or exp(i phi)) puts the most mass on it that any can; its other support
points are the roots of the kernel polynomial K(x) = q^H v(x), q = M^-1 v(x_0), v(x) = (1, x,
.., x^n) (n = count / 2 for both bases), and its weights match the moments 0..n. The fraction of
the optical depth in front of the receiver is the weight of the support points before x_0 plus
``overestimation`` times x_0's own weight (0: the lower bound, which leaks light; 1: the upper
bound). For the trigonometric basis "before" is counted from the middle of the wrapping zone
(phi = pi), where no particle can be. T = exp(-b_0 F).

This module solves M q = v(x_0) with numpy.linalg, finds the roots with numpy.roots (companion
eigenvalues) and the weights from the Vandermonde system of the moments 0..n: a different
algorithm from the GLSL's (Gauss-Jordan inverse, Durand-Kerner roots, Christoffel weights), so
the two check each other.

The quantization transform for 16-bit storage of 4 power moments (Peters & Klein, "Moment
Shadow Mapping", I3D 2015, eq. 5: the linear map of (u, u^2, u^3, u^4), u in [0, 1], that
spreads the moments over the unit cube and makes their rounding errors least harmful) is here
too: ``quantization_matrices`` composes it with u = (z + 1) / 2 into one affine map of the stored
(b_0, .., b_4) and its inverse; being linear in (b_0, .., b_4) it commutes with the additive
splat, so each particle adds its transformed terms.
"""
from __future__ import annotations

import math

import numpy as np

WRAPPING_ZONE = 0.1 * math.pi  # radians; MBOIT's usual wrapping-zone angle
# The distribution the bias pulls the normalized power moments towards: for 4 moments MBOIT's
# (0, 0.375, 0, 0.375), the moments of mass 3/16, 5/8, 3/16 at -1, 0, 1; for 8 (which need 5
# support points) those of the uniform distribution on [-1, 1], 1 / (j + 1) for even j. The
# trigonometric moments are pulled towards 0, the uniform distribution on the circle.
POWER_BIAS = {4: (0.0, 0.375, 0.0, 0.375),
              8: tuple(0.0 if j % 2 else 1.0 / (j + 1) for j in range(1, 9))}
# Peters & Klein 2015, eq. 5, as printed there: the row vector (u, u^2, u^3, u^4) times this
# matrix, plus MSM_OFFSET (so q = MSM_MATRIX^T (u, ..) + MSM_OFFSET: the moment curve, u in
# [0, 1], lands in the unit cube).
MSM_MATRIX = np.array([[-2.07224649, 13.7948857237, 0.105877704, 9.7924062118],
                       [32.23703778, -59.4683975703, -1.9077466311, -33.7652110555],
                       [-68.571074599, 82.0359750338, 9.3496555107, 47.9456096605],
                       [39.3703274134, -35.364903257, -6.6543490743, -23.9728048165]])
MSM_OFFSET = np.array([0.035955884801, 0.0, 0.0, 0.0])
# When the biased moments are still outside the moment space (their matrix not positive
# definite: float16 sums, and the quantization transform's inverse amplifying their rounding,
# issue 36), the bias is raised REBIAS_FACTOR-fold, up to REBIAS_STEPS times, the last time to 1
# (the bias distribution itself, always valid): the reconstruction the bias makes conservative,
# never a failed solve read as full light.
REBIAS_FACTOR = 10.0
REBIAS_STEPS = 8
REBIAS_FLOOR = 1e-7  # a zero bias is raised from here


def channel_count(count: int) -> int:
    """Values a texel stores: b_0 and ``count`` moments (real and imaginary parts)."""
    if count not in (4, 8):
        raise ValueError(f"moments.count={count}: expected 4 or 8")
    return count + 1


def trig_phase(depth):
    """Volume depth [0, 1] -> angle on the circle, leaving the wrapping zone around +-pi empty."""
    return (math.pi - 0.5 * WRAPPING_ZONE) * (2.0 * np.asarray(depth, np.float64) - 1.0)


def moment_terms(depth, basis: str, count: int) -> np.ndarray:
    """(..., count + 1) the moment terms of unit optical depth at ``depth`` (channel order of the
    map: 1, z, .., z^count; or 1, cos phi, sin phi, cos 2 phi, sin 2 phi, ...)."""
    d = np.asarray(depth, np.float64)
    if basis == "power":
        z = 2.0 * d - 1.0
        return np.stack([z ** j for j in range(count + 1)], axis=-1)
    phi = trig_phase(d)
    out = [np.ones_like(d)]
    for j in range(1, count // 2 + 1):
        out += [np.cos(j * phi), np.sin(j * phi)]
    return np.stack(out, axis=-1)


def map_channels(tau, depth, basis: str, count: int) -> np.ndarray:
    """(count + 1, ...) a texel's channels: the sum over particles (last axis of ``tau``, (..., N))
    of tau_i times their terms at depth_i (N,)."""
    terms = moment_terms(depth, basis, count)  # (N, C)
    return np.moveaxis(np.asarray(tau, np.float64) @ terms, -1, 0)


def quantization_matrices() -> tuple[np.ndarray, np.ndarray]:
    """(Q, Q^-1), 5x5: stored = Q (b_0, .., b_4) for 4 power moments of z in [-1, 1]; row 0 keeps
    b_0, rows 1..4 are the MSM transform of the moments of u = (z + 1) / 2 plus MSM_OFFSET b_0."""
    to_u = np.zeros((5, 5))  # moments of u from those of z: u^k = 2^-k sum_j C(k, j) z^j
    for k in range(5):
        for j in range(k + 1):
            to_u[k, j] = math.comb(k, j) / 2.0 ** k
    q = np.zeros((5, 5))
    q[0, 0] = 1.0
    q[1:, :] = MSM_MATRIX.T @ to_u[1:, :]
    q[1:, 0] += MSM_OFFSET
    return q, np.linalg.inv(q)


def _normalized(ch, basis: str, count: int, bias: float) -> np.ndarray:
    """Complex moments m_0..m_n (m_0 = 1) of the normalized distribution, biased."""
    b0 = ch[0]
    if basis == "power":
        m = np.concatenate([[1.0], np.asarray(ch[1:], np.float64) / b0])
        m[1:] = (1.0 - bias) * m[1:] + bias * np.asarray(POWER_BIAS[count])
        return m.astype(np.complex128)
    c = np.asarray(ch[1::2], np.float64) + 1j * np.asarray(ch[2::2], np.float64)
    return np.concatenate([[1.0 + 0j], (1.0 - bias) * c / b0])


def _moment_matrix(m, basis: str, n: int) -> np.ndarray:
    """Hankel (m_{j+k}) for power moments, Hermitian Toeplitz (m_{j-k}, m_{-j} = conj m_j)."""
    if basis == "power":
        return np.array([[m[j + k] for k in range(n + 1)] for j in range(n + 1)])
    return np.array([[m[j - k] if j >= k else np.conj(m[k - j]) for k in range(n + 1)] for j in range(n + 1)])


def support(ch, d, basis: str, count: int, bias: float):
    """The canonical representation through the receiver at depth d: (points (n+1,) complex with
    the receiver's first, weights (n+1,) real, the receiver's position on the line (z) or angle)."""
    n = count // 2
    m = _normalized(ch, basis, count, bias)
    for k in range(1, REBIAS_STEPS + 1):
        if np.all(np.linalg.eigvalsh(_moment_matrix(m, basis, n)) > 0.0):
            break
        m = _normalized(ch, basis, count, 1.0 if k == REBIAS_STEPS else min(max(bias, REBIAS_FLOOR) * REBIAS_FACTOR ** k, 1.0))
    x0 = 2.0 * d - 1.0 if basis == "power" else np.exp(1j * float(trig_phase(d)))
    v0 = x0 ** np.arange(n + 1)
    q = np.linalg.solve(_moment_matrix(m, basis, n), v0)
    # K(x) = sum_k conj(q_k) x^k; numpy.roots wants the highest power first.
    roots = np.roots(np.conj(q)[::-1])
    points = np.concatenate([[x0], roots])
    # Weights from the moments 0..n: sum_l w_l x_l^j = m_j (for power m_j real, x_l real).
    vander = points[None, :] ** np.arange(n + 1)[:, None]
    w = np.linalg.lstsq(vander, m[: n + 1], rcond=None)[0].real
    return points, w, x0


def fraction_before(ch, d, basis: str, count: int, bias: float, overestimation: float) -> float:
    """The bound on the fraction of b_0 in front of depth d (see the module doc), unclamped."""
    points, w, x0 = support(ch, d, basis, count, bias)
    if basis == "power":
        before = points[1:].real < x0.real
    else:  # angles in (-pi, pi]: the cut is the middle of the wrapping zone
        before = np.angle(points[1:]) < np.angle(x0)
    return float(overestimation * w[0] + w[1:][before].sum())


def transmittance(ch, d, basis: str, count: int, bias: float, overestimation: float) -> float:
    """T at depth d in the volume of a texel with channels ``ch`` (count + 1,), stored moments
    (not quantized): 1 in front of the volume, exp(-b_0) beyond it."""
    b0 = max(float(ch[0]), 0.0)
    if d <= 0.0:
        return 1.0
    if d >= 1.0 or b0 < 1e-7:
        return math.exp(-b0)
    f = fraction_before(ch, d, basis, count, bias, overestimation)
    return math.exp(-b0 * min(max(f, 0.0), 1.0))


def variant_label(basis: str, count: int, quantize: bool = False) -> str:
    """The short name tables and plots give a variant: moments4, moments8 (power), trig4, trig8
    (trigonometric: count real values, count / 2 complex moments), `` q`` when quantized."""
    return f"{'moments' if basis == 'power' else 'trig'}{count}{' q' if quantize else ''}"
