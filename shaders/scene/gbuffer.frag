// Opaque G-buffer. Linear depth is the view-space distance along -z; 0 marks sky (cleared).
in vec3 v_world;
in vec3 v_normal;
in vec3 v_albedo;
in float v_view_depth;

layout(location = 0) out float out_linear_depth;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_albedo;
layout(location = 3) out vec4 out_position;

void main() {
    out_linear_depth = v_view_depth;
    out_normal = vec4(normalize(v_normal), 0.0);
    out_albedo = vec4(v_albedo, 1.0);
    out_position = vec4(v_world, 1.0);
}
