// Floats as uints whose unsigned order is the floats' order (-inf < ... < -0 < +0 < ... < +inf),
// so atomicMin/atomicMax on uints give an order-independent, deterministic float min/max.
uint ordered_uint(float f) {
    uint u = floatBitsToUint(f);
    return (u & 0x80000000u) != 0u ? ~u : (u | 0x80000000u);
}

float ordered_float(uint u) {
    return uintBitsToFloat((u & 0x80000000u) != 0u ? (u & 0x7fffffffu) : ~u);
}
