// The particles' closed form of (emitter seed, particle index, time); app/particles/closed_form.py
// is its numpy reference and says the model. Same uint32 hash, same float32 operations in the
// same order; `precise` keeps the compiler from fusing a*b+c into an fma where the result feeds
// a floor (the plume's age), so both sides take the same branch of the lifetime.
#include "gen/particles/closed_form.glsl"

uint pcf_lowbias32(uint x) {
    x ^= x >> 16u;
    x *= uint(PCF_HASH_M1);
    x ^= x >> 15u;
    x *= uint(PCF_HASH_M2);
    x ^= x >> 16u;
    return x;
}

uint pcf_hash(uint seed, uint index, uint stream) {
    uint key = pcf_lowbias32(seed + pcf_lowbias32(stream + uint(PCF_HASH_SALT)));
    return pcf_lowbias32(index ^ key);
}

// The top 24 bits as a float in [0, 1): exact in float32.
float pcf_unit(uint h) {
    return float(h >> 8u) * (1.0 / 16777216.0);
}

vec3 pcf_uniforms3(uint seed, uint index, uint first_stream) {
    return vec3(pcf_unit(pcf_hash(seed, index, first_stream)),
                pcf_unit(pcf_hash(seed, index, first_stream + 1u)),
                pcf_unit(pcf_hash(seed, index, first_stream + 2u)));
}

// A point of the unit ball (uniform cos(theta), phi, cube-root radius) or of the unit cube.
vec3 pcf_unit_spawn(uint shape, vec3 u) {
    if (shape == uint(PCF_SHAPE_BOX))
        return u * 2.0 - 1.0;
    float c = u.x * 2.0 - 1.0;
    float s = sqrt(max(1.0 - c * c, 0.0));
    float phi = u.y * PCF_TWO_PI;
    float r = pow(u.z, 1.0 / 3.0);
    return vec3(r * (s * cos(phi)), r * (s * sin(phi)), r * c);
}

// motion * (sin(w.x t + f.x), 0.5 sin(w.y t + f.y), cos(w.z t + f.z))
vec3 pcf_drift_wave(uint seed, uint index, float t, float motion) {
    vec3 freq = PCF_FREQ_MIN + pcf_uniforms3(seed, index, uint(PCF_STREAM_FREQ)) * PCF_FREQ_SPAN;
    vec3 phase = pcf_uniforms3(seed, index, uint(PCF_STREAM_PHASE)) * PCF_TWO_PI;
    vec3 w = freq * t + phase;
    return motion * vec3(sin(w.x), sin(w.y) * 0.5, cos(w.z));
}

// age / lifetime in [0, 1)
float pcf_plume_age_fraction(uint seed, uint index, float t, float inv_lifetime) {
    float birth = pcf_unit(pcf_hash(seed, index, uint(PCF_STREAM_BIRTH)));
    precise float x = t * inv_lifetime + birth;
    return x - floor(x);
}

// The plume's position without the wobble; path = (path_radius, path_speed rad/s),
// rise = (rise_speed, spread), both per second of age.
vec3 pcf_plume_base(vec3 center, vec3 extent, vec3 spawn, float f, float lifetime, float t,
                    vec2 path, vec2 rise) {
    float age = f * lifetime;
    float angle = path.y * (t - age);
    vec3 emitter = center + vec3(path.x * cos(angle), 0.0, path.x * sin(angle));
    vec3 size = extent + rise.y * age;
    return emitter + spawn * size + vec3(0.0, rise.x * age, 0.0);
}
