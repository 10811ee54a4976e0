// render.gbuffer_path=compute, its raster half: the depth and, per pixel, which triangle of the
// receivers' mesh covers it (gl_PrimitiveID + 1; 0, the clear, where none does), as a float:
// exact for indices below 2^24 (app/passes/geometry.py refuses larger meshes). One 32-bit
// target instead of the fragment path's four (36 bytes a pixel); gbuffer.comp resolves the rest.
layout(location = 0) out float out_triangle;

void main() {
    out_triangle = float(gl_PrimitiveID + 1);
}
