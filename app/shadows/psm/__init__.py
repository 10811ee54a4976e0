"""psm.mode=psm, Particle Shadow Mapping: technique.py (resources, the frame's steps, the
propagation), layout.py (texture sizes and memory), volume.py (the light-space volume fit),
raster.py, compute.py and binned.py (the three voxelizations; binned fuses propagation in), binding.py (sampling), constants.py (the
numbers and parameter blocks its GLSL shares, shaders/shadows/psm/)."""
