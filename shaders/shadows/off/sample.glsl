// psm.mode=off (app/shadows/off/technique.py): no particle casts a shadow.
float particle_transmittance(vec3 world) {
    return 1.0;
}
