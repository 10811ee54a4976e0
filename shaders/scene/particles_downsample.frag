// Off-screen particles, step particles.downsample_depth: per low-res tile, the NEAREST opaque
// depth of its full-res pixels into the depth attachment (the low-res particle draw tests
// against it, so a particle fragment that passes lies in front of every opaque surface of the
// tile: nothing behind opaque geometry shows through, at the price of particles missing in the
// tile's farther pixels, which the upsample's edge handling repairs), and the (min, max) view
// depth into colour 0 (the depth-edge test of scene/particles_offscreen.glsl). Colour 1, the
// particles' (colour, transmittance), starts at (0, 0, 0, 1): nothing drawn, all light through.
#include "scene/particles_offscreen.glsl"

uniform sampler2D u_depth;         // gbuffer.depth through a sampler without compare mode
uniform sampler2D u_linear_depth;  // view depth, 0 = sky
uniform int u_factor;
uniform float u_far;

layout(location = 0) out vec2 out_minmax;
layout(location = 1) out vec4 out_particles;

void main() {
    ivec2 tile = ivec2(gl_FragCoord.xy);
    ivec2 full = textureSize(u_linear_depth, 0);
    float nearest = 1.0;
    vec2 minmax = vec2(3.0e38, 0.0);
    for (int j = 0; j < u_factor; ++j) {
        for (int i = 0; i < u_factor; ++i) {
            ivec2 p = tile * u_factor + ivec2(i, j);
            if (any(greaterThanEqual(p, full))) continue;  // the last tiles of an odd size (iDivUp)
            nearest = min(nearest, texelFetch(u_depth, p, 0).r);
            float z = texelFetch(u_linear_depth, p, 0).r;
            z = z > 0.0 ? z : u_far;
            minmax = vec2(min(minmax.x, z), max(minmax.y, z));
        }
    }
    gl_FragDepth = nearest;
    out_minmax = minmax;
    out_particles = vec4(0.0, 0.0, 0.0, 1.0);
}
