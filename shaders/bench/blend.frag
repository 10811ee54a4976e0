// Blend-rate probe (psmlab bench): one colour, blended "over" (the particles' ALPHA_BLEND) into
// an RGBA16F target like the HDR image the particles draw into; the fragment shader costs
// nothing beside the blend, so the draw runs at the rate of the units that blend and write.
uniform vec4 u_color;
out vec4 out_color;
void main() { out_color = u_color; }
