// The Alchemy AO estimator as pure functions: no uniforms, no samplers (docs/algorithms.md §1).
//
//   A = max(0, 1 − (2σ/s) · Σ_i max(0, v_i·n̂ + z_C·β) / (v_i·v_i + ε))^k
//
// v_i = P_i − C in camera space, n̂ the unit normal at C, z_C < 0 (lib/depth.glsl), so the
// bias term z_C·β = −β·d grows with distance.

// Offset in pixels of one spiral tap (docs/algorithms.md §1): tap i of n has α = (i + 0.5)/n and
// θ = 2π·τ·α + φ, at radius max(0.75 px, α·r′), so no tap lands on the centre. The tap's
// unrotated direction and α come precomputed, tap = (cos θ′, sin θ′, α) with θ′ = 2π·τ·α
// (app/derived.py spiral_taps), and rot = (cos φ, sin φ) is the pixel's rotation
// (lib/noise.glsl), taken once per pixel: a tap costs a 2×2 rotation, not a sin and a cos.
vec2 alchemy_tap_offset(vec3 tap, vec2 rot, float r_px) {
    vec2 dir = vec2(rot.x * tap.x - rot.y * tap.y, rot.y * tap.x + rot.x * tap.y);
    return max(0.75, tap.z * r_px) * dir;
}

// One term of the sum. Returns 0 (never NaN) for coincident points: the numerator is
// positive only when v·n̂ > β·d ≥ 0, which needs v ≠ 0.
float alchemy_term(vec3 v, vec3 n_C, float z_C, float beta, float epsilon,
                   bool radius_cutoff, float r) {
    float vv = dot(v, v);
    float num = dot(v, n_C) + z_C * beta;
    if (!(num > 0.0)) {
        return 0.0;
    }
    if (radius_cutoff && !(vv < r * r)) {
        return 0.0;
    }
    return num / (vv + epsilon);
}

// A from the sum of n terms; finite and in [0, 1] for any finite or infinite sum.
float alchemy_resolve(float sum, int n, float sigma, float k) {
    float x = 1.0 - (2.0 * sigma / float(n)) * sum;
    if (!(x > 0.0)) {
        return 0.0;  // also catches NaN from 0·inf
    }
    return min(pow(min(x, 1.0), k), 1.0);
}
