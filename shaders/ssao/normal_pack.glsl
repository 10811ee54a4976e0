// ssao.normal_fetch=layers_oct: a world normal in 32 bits, octahedral (Cigolle et al. 2014,
// "A Survey of Efficient Representations for Independent Unit Vectors") in two 16-bit snorms.
// Half the bytes of the RGBA16F layers for the deinterleave to write and the AO step to read;
// the direction is kept to ~1e-4 rad. packSnorm2x16 never gives -32768, so 0x80008000 marks
// "no normal" (a zero G-buffer normal: sky, or texels past the image edge).
const uint SSAO_NO_NORMAL = 0x80008000u;

vec2 ssao_oct_sign(vec2 v) { return vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0); }

uint ssao_pack_normal(vec3 n) {
    float l1 = abs(n.x) + abs(n.y) + abs(n.z);
    if (!(l1 > 1e-12)) return SSAO_NO_NORMAL;
    n /= l1;
    vec2 e = n.z >= 0.0 ? n.xy : (1.0 - abs(n.yx)) * ssao_oct_sign(n.xy);
    return packSnorm2x16(e);
}

// Not normalized (the AO normalizes the view-space normal); zero for "no normal".
vec3 ssao_unpack_normal(uint u) {
    if (u == SSAO_NO_NORMAL) return vec3(0.0);
    vec2 e = unpackSnorm2x16(u);
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    float t = max(-n.z, 0.0);
    n.xy -= t * ssao_oct_sign(n.xy);
    return n;
}
