// What a G-buffer texel holds, for both render.gbuffer_path values (gbuffer.frag writes it from
// the rasterizer's interpolants, gbuffer.comp from the visibility buffer's triangle). Linear
// depth is the view-space distance along -z; a texel no receiver covers holds 0 everywhere
// (sky), as the fragment path's clear leaves it.
struct GbufferTexel {
    float linear_depth;
    vec4 normal;
    vec4 albedo;
    vec4 position;
};

GbufferTexel gbuffer_texel(vec3 world, vec3 normal, vec3 albedo, float view_depth) {
    return GbufferTexel(view_depth, vec4(normalize(normal), 0.0), vec4(albedo, 1.0), vec4(world, 1.0));
}
