// Opaque shadow map lookup: 3x3 PCF with hardware depth comparison.
uniform sampler2DShadow u_shadow_map;
#include "gen/scene/light.glsl"

float opaque_visibility(vec3 world, vec3 normal, vec3 light_dir) {
    // Normal offset: move the lookup off the surface along the normal, more at grazing light.
    float slope = 1.0 - abs(dot(normal, light_dir));
    vec4 clip = u_shadow_matrix * vec4(world + normal * (u_shadow_bias * (1.0 + 4.0 * slope)), 1.0);
    vec3 p = clip.xyz / clip.w * 0.5 + 0.5;
    if (any(lessThan(p, vec3(0.0))) || any(greaterThan(p, vec3(1.0)))) return 1.0;
    vec2 texel = 1.0 / vec2(textureSize(u_shadow_map, 0));
    float sum = 0.0;
    for (int y = -1; y <= 1; ++y)
        for (int x = -1; x <= 1; ++x)
            sum += texture(u_shadow_map, vec3(p.xy + vec2(x, y) * texel, p.z - 0.0005));
    return sum / 9.0;
}
