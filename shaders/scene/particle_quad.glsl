// A particle's quad facing the viewer, shared by the two draws of particles.expand
// (app/passes/particles.py): the strip scene/particle.geom emits and the two triangles per
// particle of the vertex-pulled scene/particle.vert, so both put the same corners at the same
// clip positions and rasterize the same pixels.
uniform mat4 u_view_proj;
uniform vec3 u_cam_right;
uniform vec3 u_cam_up;

// Corner i (0..3) of the strip, in units of the radius: (-1, -1), (1, -1), (-1, 1), (1, 1).
vec2 particle_corner(int i) {
    return vec2(i & 1, i >> 1) * 2.0 - 1.0;
}

// psm.fetch=vertex: the quad as GRID^2 cells, each two triangles (a, b, c) and (c, b, d) of its
// corners a = (i, j), b = (i, j + 1), c = (i + 1, j), d = (i + 1, j + 1): the triangles of the
// strip of row j that scene/particle.geom emits, which scene/particle.vert pulls one at a time.
// Vertex k (0..5) of cell (i, j), in units of the radius.
const ivec2 PARTICLE_CELL_CORNERS[6] = ivec2[6](ivec2(0, 0), ivec2(0, 1), ivec2(1, 0), ivec2(1, 0), ivec2(0, 1),
                                                ivec2(1, 1));

vec2 particle_grid_point(ivec2 point, int grid) {
    return vec2(point) / float(grid) * 2.0 - 1.0;
}

vec3 particle_corner_world(vec4 position_radius, vec2 corner) {
    return position_radius.xyz + position_radius.w * (corner.x * u_cam_right + corner.y * u_cam_up);
}
