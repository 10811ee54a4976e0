// Writes a particle's local transmittance (or optical depth) to its slice's channel and the
// neutral value to the other three; the blend unit multiplies (or adds) it into the PSM. The
// external map (SPLAT_FLAT) is the one-channel rgba8 case: 1 - opacity, multiplied.
#include "common/particle.glsl"
#include "shadows/psm/encoding.glsl"

flat in int f_channel;
flat in float f_alpha;
in vec2 f_offset;

layout(location = 0) out vec4 out_value;

void main() {
    if (f_channel < 0) {  // coverage mask: the whole (grown) quad, no falloff
        out_value = vec4(PSM_COVERED);
        return;
    }
    float q = dot(f_offset, f_offset);
    if (q >= 1.0) discard;
    vec4 v = vec4(PSM_EMPTY);
    v[f_channel] = psm_local_value(f_alpha * particle_falloff(q));
    out_value = v;
}
