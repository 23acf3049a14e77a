// Finiteness tests for values read back from float targets, so that one NaN or Inf in the
// G-buffer stays one bad pixel instead of spreading through a filter or an upsample.
// Written as comparisons, which are false for NaN, so a single test covers NaN and ±Inf.

// Magnitudes at or beyond this count as infinite: just under FLT_MAX ≈ 3.4028e38.
const float FINITE_MAX = 3.0e38;

bool is_finite(float x) {
    return x > -FINITE_MAX && x < FINITE_MAX;
}

bool is_finite(vec3 v) {
    return is_finite(v.x) && is_finite(v.y) && is_finite(v.z);
}

// x where it is finite, else fallback.
float finite_or(float x, float fallback) {
    return is_finite(x) ? x : fallback;
}

// A camera-space z_C that is a finite number in front of the camera (z_C < 0, lib/depth.glsl).
bool finite_in_front(float z) {
    return z < 0.0 && is_finite(z);
}
