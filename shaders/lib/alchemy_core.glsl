// The Alchemy AO estimator as pure functions: no uniforms, no samplers (docs/algorithms.md §1).
//
//   A = max(0, 1 − (2σ/s) · Σ_i max(0, v_i·n̂ + z_C·β) / (v_i·v_i + ε))^k
//
// v_i = P_i − C in camera space, n̂ the unit normal at C, z_C < 0 (lib/depth.glsl), so the
// bias term z_C·β = −β·d grows with distance.

// The spiral taps (docs/algorithms.md §1): tap i of n has α_i = (i + 0.5)/n and
// θ_i = Δ·(i + 0.5) + φ with Δ = 2π·τ_n/n and φ the pixel's rotation (lib/noise.glsl), at
// radius max(0.75 px, α_i·r′), so no tap lands on the centre. Successive taps differ by the
// fixed turn Δ, so the direction is rotated from tap to tap by (cos Δ, sin Δ), precomputed
// per band count with (cos Δ/2, sin Δ/2): band = (cos Δ, sin Δ, cos Δ/2, sin Δ/2)
// (app/derived.py spiral_steps). A pixel takes one sin and cos, of φ; a tap, a 2×2 rotation.

// Direction of tap 0: rot = (cos φ, sin φ) turned by Δ/2.
vec2 alchemy_spiral_start(vec2 rot, vec4 band) {
    return vec2(rot.x * band.z - rot.y * band.w, rot.y * band.z + rot.x * band.w);
}

// Direction of the next tap: dir turned by Δ.
vec2 alchemy_spiral_next(vec2 dir, vec4 band) {
    return vec2(dir.x * band.x - dir.y * band.y, dir.y * band.x + dir.x * band.y);
}

// Offset in pixels of tap i in direction dir, r_step = r′/n: max(0.75, (i + 0.5)·r′/n)·dir.
vec2 alchemy_tap_offset(int i, float r_step, vec2 dir) {
    return max(0.75, (float(i) + 0.5) * r_step) * dir;
}

// One term of the sum, with the bias term z_C·β as an argument (bias = z_C·β) and ``keep``,
// the caller's verdict on the tap: false for a sky tap and, with the radius cut-off, past r.
// Returns 0 (never NaN) for coincident points, for a NaN v and when not kept: the numerator
// is positive only when v·n̂ > β·d ≥ 0, which needs v ≠ 0. Written as one select, not early
// returns: a SIMD rasteriser (llvmpipe) runs every branch of its lanes anyway.
float alchemy_term(vec3 v, vec3 n_C, float bias, float epsilon, bool keep) {
    float num = dot(v, n_C) + bias;
    float term = num / (dot(v, v) + epsilon);
    return (num > 0.0 && keep) ? term : 0.0;
}

// A from the sum of n terms; finite and in [0, 1] for any finite or infinite sum. With
// k_is_one the contrast exponent is 1 and the pow (a log and an exp) is skipped.
float alchemy_resolve(float sum, int n, float sigma, float k, bool k_is_one) {
    float x = 1.0 - (2.0 * sigma / float(n)) * sum;
    if (!(x > 0.0)) {
        return 0.0;  // also catches NaN from 0·inf
    }
    return k_is_one ? min(x, 1.0) : min(pow(min(x, 1.0), k), 1.0);
}
