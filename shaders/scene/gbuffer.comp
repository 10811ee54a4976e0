// render.gbuffer_path=compute, its compute half: each pixel's G-buffer texel from the triangle
// the visibility buffer names (visibility.frag). The pixel centre's ray from the eye meets the
// triangle's plane; the hit's barycentric weights interpolate the vertices' normal and albedo,
// as the rasterizer's perspective-correct interpolation does at the same point. Coverage is the
// rasterizer's (the same draw wrote the depth), so only rounding separates the two paths.
#include "gen/scene/gbuffer_constants.glsl"
#include "scene/gbuffer_texel.glsl"
layout(local_size_x = SCREEN_GROUP_X, local_size_y = SCREEN_GROUP_Y) in;

layout(binding = GBUFFER_VISIBILITY_UNIT) uniform sampler2D u_visibility;
// The receivers' vertices as the draw reads them (app/meshes.py: position, normal, albedo).
layout(std430, binding = GBUFFER_MESH_BUFFER) readonly buffer Mesh { float mesh[]; };
layout(r32f, binding = GBUFFER_IMAGE_LINEAR_DEPTH) uniform writeonly image2D u_linear_depth;
layout(rgba16f, binding = GBUFFER_IMAGE_NORMAL) uniform writeonly image2D u_normal;
layout(rgba8, binding = GBUFFER_IMAGE_ALBEDO) uniform writeonly image2D u_albedo;
layout(rgba32f, binding = GBUFFER_IMAGE_POSITION) uniform writeonly image2D u_position;

uniform mat4 u_inv_view_proj;
uniform mat4 u_view;
uniform vec3 u_eye;
uniform ivec2 u_size;

vec3 mesh_vec3(uint vertex, int offset) {
    uint at = vertex * uint(GBUFFER_VERTEX_FLOATS) + uint(offset);
    return vec3(mesh[at], mesh[at + 1u], mesh[at + 2u]);
}

void store(ivec2 p, GbufferTexel g) {
    imageStore(u_linear_depth, p, vec4(g.linear_depth));
    imageStore(u_normal, p, g.normal);
    imageStore(u_albedo, p, g.albedo);
    imageStore(u_position, p, g.position);
}

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_size))) return;
    float id = texelFetch(u_visibility, p, 0).r;
    if (id < 0.5) {  // no receiver: the fragment path's cleared texel
        store(p, GbufferTexel(0.0, vec4(0.0), vec4(0.0), vec4(0.0)));
        return;
    }
    uint first = 3u * (uint(id) - 1u);
    vec3 a = mesh_vec3(first, 0), b = mesh_vec3(first + 1u, 0), c = mesh_vec3(first + 2u, 0);
    vec2 ndc = (vec2(p) + 0.5) / vec2(u_size) * 2.0 - 1.0;
    vec4 far = u_inv_view_proj * vec4(ndc, 1.0, 1.0);
    vec3 dir = far.xyz / far.w - u_eye;
    vec3 e0 = b - a, e1 = c - a;
    vec3 n = cross(e0, e1);
    vec3 hit = u_eye + dir * (dot(n, a - u_eye) / dot(n, dir));
    // barycentric weights of the hit in the triangle (its plane: no projection needed)
    vec3 e2 = hit - a;
    float d00 = dot(e0, e0), d01 = dot(e0, e1), d11 = dot(e1, e1), d20 = dot(e2, e0), d21 = dot(e2, e1);
    float inv = 1.0 / (d00 * d11 - d01 * d01);
    float wb = (d11 * d20 - d01 * d21) * inv, wc = (d00 * d21 - d01 * d20) * inv, wa = 1.0 - wb - wc;
    vec3 normal = wa * mesh_vec3(first, 3) + wb * mesh_vec3(first + 1u, 3) + wc * mesh_vec3(first + 2u, 3);
    vec3 albedo = wa * mesh_vec3(first, 6) + wb * mesh_vec3(first + 1u, 6) + wc * mesh_vec3(first + 2u, 6);
    store(p, gbuffer_texel(hit, normal, albedo, -(u_view * vec4(hit, 1.0)).z));
}
