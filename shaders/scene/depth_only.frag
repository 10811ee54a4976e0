// Opaque shadow map: depth is all that is written.
void main() {}
