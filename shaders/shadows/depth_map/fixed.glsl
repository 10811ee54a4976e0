// 64-bit fixed-point sums for psm.map_accumulate=binned (shadows/depth_map/binned.comp), in
// two 32-bit words, order-independent (integer addition); tests/shadows/test_depth_map_binned.py
// checks them against numpy's int64 arithmetic.
// The fixed point: (hi, lo) holds 2^FIXED_SHIFT x as hi + lo 2^-32 (hi two's complement), so a
// unit is 2^-40 and |sum| < 2^23 (saturated beyond: T = exp(-8e6) is 0 long before). A value
// keeps float32's relative precision down to |x| ~ 2^-16 (tau z^8 of a thin particle), where
// 2^-32 units would round it to 1e-5 and bend the moments' Hankel matrices.
const float FIXED_SCALE = 256.0;  // 2^FIXED_SHIFT, FIXED_SHIFT = 8

// (hi, lo) += x. 2^8 |x| is split exactly (a float's fraction is a float; 2^32 times it an
// integer below 2^32) but for bits below 2^-40, which are dropped.
void fixed_add(inout int hi, inout uint lo, float x) {
    float a = abs(x) * FIXED_SCALE, whole = floor(a);
    int h = int(whole);
    uint l = uint((a - whole) * 4294967296.0);
    if (x < 0.0) {  // -(h + l 2^-32) in 64-bit two's complement
        h = ~h + (l == 0u ? 1 : 0);
        l = ~l + 1u;
    }
    uint carry;
    lo = uaddCarry(lo, l, carry);
    int sum = hi + h + int(carry);  // GLSL integer addition wraps; saturate instead
    bool over = h >= 0 ? sum < hi : sum > hi;
    hi = over ? (h >= 0 ? 0x7fffffff : int(0x80000000u)) : sum;
    lo = over ? (h >= 0 ? 0xffffffffu : 0u) : lo;
}

float fixed_value(int hi, uint lo) {
    if (hi == int(0x80000000u)) return -2147483648.0 / FIXED_SCALE;  // saturated below: no magnitude in 32 bits
    if (hi < 0) {  // the magnitude, so that its fraction keeps a float's precision
        uint m = ~lo + 1u;
        return -(float(~hi + (lo == 0u ? 1 : 0)) + float(m) * (1.0 / 4294967296.0)) * (1.0 / FIXED_SCALE);
    }
    return (float(hi) + float(lo) * (1.0 / 4294967296.0)) * (1.0 / FIXED_SCALE);
}
