// The deinterleaved depth as a storage buffer of floats (ssao.layer_fetch=buffer, compute path):
// the same texels as the R32F layer array, read by the AO step through the load/store units
// instead of the texture units. Layer-major; each layer row-major with a pitch of
// u_layer_pitch floats, a multiple of SSAO_LAYER_PITCH_ALIGN = 32 (rows start on 128-byte
// lines). An AO warp is 8x4 texels of one layer with one offset per sample (ssao/ao_main.glsl),
// so its 32 loads of a sample are 4 rows of 32 bytes: 4 sectors when the window is 8-aligned
// in x, else 8; the deinterleave's stores are 8x4 aligned blocks, 4 full sectors. Only texels
// of the layer (g < iDivUp(size, N)) are written, and the AO reads only texels inside the image.
// The includer defines SSAO_LAYER_ACCESS (readonly or writeonly).
// u_layer_pitch (floats per row of a layer) and u_layer_rows (rows per layer: iDivUp(H, N)) are
// in the SsaoRun block.
#include "gen/ssao/constants.glsl"
#include "gen/ssao/run_block.glsl"
layout(std430, binding = SSAO_B_DEPTH_LAYERS) SSAO_LAYER_ACCESS restrict buffer SsaoDepthLayers { float ssao_depth_layers[]; };

int ssao_layer_index(ivec3 g) { return (g.z * u_layer_rows + g.y) * u_layer_pitch + g.x; }
