// The particle opacity profile shared by every pass and by app/reference/transmittance.py:
//   alpha(d) = alpha * (1 - (d/r)^2)^2 for d < r, 0 beyond.
// q = (d/r)^2, so callers pass the squared normalized distance and no sqrt is needed.
float particle_falloff(float q) {
    float k = max(1.0 - q, 0.0);
    return k * k;
}
