// A particle-shadow technique made by tests/shadows/test_technique.py alone: T = 0.375 everywhere.
float particle_transmittance(vec3 world) {
    return 0.375;
}
