// Used by tests/test_math3d.py: applies u_m to points as GLSL does (column-major mat4 * vec4).
layout(local_size_x = 2) in;
layout(std430, binding = 0) buffer Points { vec4 p[]; };
uniform mat4 u_m;
void main() { p[gl_LocalInvocationIndex] = u_m * p[gl_LocalInvocationIndex]; }
