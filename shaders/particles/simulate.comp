#version 430
// particles.buffer from the closed form at u_time: one thread per particle
// (app/particles/simulate.py packs the emitter table; closed_form.glsl holds the math).
#include "gen/particles/simulate.glsl"
#include "gen/particles/sim_params.glsl"
#include "particles/closed_form.glsl"

layout(local_size_x = SIM_GROUP) in;

layout(std430, binding = SIM_EMITTERS_BUFFER) readonly buffer Emitters { uvec4 emitters[]; };
layout(std430, binding = SIM_PARTICLES_BUFFER) writeonly buffer Records { vec4 records[]; };

vec4 slot(uint e, int s) {
    return uintBitsToFloat(emitters[e * uint(SIM_EMITTER_SLOTS) + uint(s)]);
}

void main() {
    // records[] is this dispatch's chunk of particles.buffer, from particle u_first on.
    uint local = (gl_WorkGroupID.y * u_groups_x + gl_WorkGroupID.x) * uint(SIM_GROUP) + gl_LocalInvocationIndex;
    if (local >= u_count)
        return;
    uint i = u_first + local;
    // The emitter holding particle i: the table is in particle order (a few rows).
    uint e = 0u;
    uvec4 head = emitters[0];
    while (i >= head.x + head.y && e + 1u < u_emitters) {
        e += 1u;
        head = emitters[e * uint(SIM_EMITTER_SLOTS) + uint(SIM_SLOT_HEAD)];
    }
    uint index = i - head.x, seed = head.z, shape = head.w & 0xffu, kind = head.w >> 8u;
    vec4 center_radius = slot(e, SIM_SLOT_CENTER_RADIUS);
    vec4 extent_motion = slot(e, SIM_SLOT_EXTENT_MOTION);
    vec4 color_alpha = slot(e, SIM_SLOT_COLOR_ALPHA);
    vec3 spawn = pcf_unit_spawn(shape, pcf_uniforms3(seed, index, uint(PCF_STREAM_SPAWN)));
    vec3 wave = pcf_drift_wave(seed, index, u_time, extent_motion.w);
    vec3 base;
    float alpha = color_alpha.w;
    if (kind == uint(PCF_KIND_PLUME)) {
        vec4 rise = slot(e, SIM_SLOT_PLUME_RISE);  // rise_speed, spread, lifetime, 1 / lifetime
        vec4 path = slot(e, SIM_SLOT_PLUME_PATH);  // path_radius, path_speed
        float f = pcf_plume_age_fraction(seed, index, u_time, rise.w);
        base = pcf_plume_base(center_radius.xyz, extent_motion.xyz, spawn, f, rise.z, u_time, path.xy, rise.xy);
        alpha *= 1.0 - f;
    } else {
        base = center_radius.xyz + spawn * extent_motion.xyz;
    }
    records[2u * local] = vec4(base + wave, center_radius.w);
    records[2u * local + 1u] = vec4(color_alpha.xyz, alpha);
}
