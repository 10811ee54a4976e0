vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}
// Filmic-ish curve (Reinhard on luminance-preserving channels); keeps the image in [0, 1].
vec3 tonemap(vec3 c) {
    return c / (1.0 + c);
}
