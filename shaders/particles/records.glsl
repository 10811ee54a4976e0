// The particle records every pass reads (app/frame.py: particles.buffer), at storage binding
// PARTICLES_RECORDS of gen/particles/bounds_sort.glsl.
struct ParticleRecord {
    vec4 position_radius;
    vec4 color_alpha;
};
layout(std430, binding = PARTICLES_RECORDS) readonly buffer Particles { ParticleRecord particles[]; };
