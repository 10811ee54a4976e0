// Lighting of the opaque receivers: sun through the opaque shadow map and the particle
// shadow (PSM, external map or none), sky ambient through SSAO.
#include "scene/opaque_shadow.glsl"
#include "shadows/technique.glsl"

in vec2 v_uv;
uniform sampler2D u_normal;
uniform sampler2D u_albedo;
uniform sampler2D u_position;
uniform sampler2D u_ao;
uniform vec3 u_eye;

layout(location = 0) out vec4 out_color;

vec3 sky(vec3 dir) {
    float h = clamp(dir.y * 0.5 + 0.5, 0.0, 1.0);
    return mix(vec3(0.55, 0.6, 0.68), vec3(0.25, 0.42, 0.72), h);
}

void main() {
    vec4 pos = texture(u_position, v_uv);
    if (pos.w == 0.0) {
        // Sky: a gradient by screen height (the view ray is not needed for a backdrop).
        out_color = vec4(sky(vec3(0.0, v_uv.y * 2.0 - 0.6, 0.0)), 1.0);
        return;
    }
    vec3 n = normalize(texture(u_normal, v_uv).xyz);
    vec3 albedo = texture(u_albedo, v_uv).rgb;
    float ao = texture(u_ao, v_uv).r;
    vec3 l = -u_light_dir;
    float ndotl = max(dot(n, l), 0.0);
    float vis = ndotl > 0.0 ? opaque_visibility(pos.xyz, n, u_light_dir) : 0.0;
    float t = vis > 0.0 ? particle_transmittance(pos.xyz) : 1.0;
    vec3 direct = u_light_color * u_light_intensity * ndotl * vis * t;
    vec3 ambient = u_ambient * ao * mix(vec3(0.35, 0.33, 0.3), vec3(0.55, 0.65, 0.85), n.y * 0.5 + 0.5);
    out_color = vec4(albedo * (direct / 3.14159265 + ambient), 1.0);
}
