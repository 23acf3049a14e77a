// Ground-Truth Ambient Occlusion (Jimenez, Wu, Pesce, Jarabo 2016), in the structure of Intel's
// XeGTAO, as pure functions: no uniforms, no samplers (docs/algorithms.md §4b).
//
// GTAO estimates the cosine-weighted visibility of the hemisphere around n̂ within a radius R,
// the integral our `ao` truth traces. It cuts that hemisphere into N_φ slices: half-planes
// through the view vector V = −C/|C| at screen angles φ_i. In slice i let n_i be the angle
// between V and n̂'s projection n̂_p into the slice (signed toward the slice's +ω side), and
// h₀ ≤ 0 ≤ h₁ the horizon angles from V on its two sides: the steepest direction to a
// depth-buffer point within R, never below the tangent plane (h ∈ [n − π/2, n + π/2]). The
// visible part of the slice's cosine lobe is then, in closed form,
//
//   a(h₀, h₁, n) = ¼(cos n + 2h₀ sin n − cos(2h₀ − n)) + ¼(cos n + 2h₁ sin n − cos(2h₁ − n))
//
// (∫ cos(θ − n)·|sin θ| dθ from h₀ to h₁; |sin θ| is the solid angle's measure in slices),
// and the fully open slice is a(n − π/2, n + π/2, n) = cos n + n sin n. Every slice weighs by
// |n̂_p|, and
//
//   V = Σ_i |n̂_p,i|·a(h₀,i, h₁,i, n_i) / Σ_i |n̂_p,i|·(cos n_i + n_i sin n_i)
//   A = clamp(1 − c·(1 − V), 0, 1)
//
// [choice] The paper (and XeGTAO) divide by the slice count: unbiased over random φ, but on a
// tilted open plane each slice's open value differs from 1 (up to ±30 % at 45°) and the clamp
// to [0, 1] keeps only the dark half, so an open plane would read < 1. Dividing by the open
// slices' own sum (a ratio estimator, consistent as N_φ grows) makes an open plane exactly 1.
// [choice] c is a linear contrast (c = 1: V itself, the `ao` truth's estimate) instead of
// XeGTAO's final power 2.2, so a calibration gain scales 1 − A exactly.
//
// Each side takes N steps at distances s_j·r′ px, s_j = ((j + ξ)/N)² (XeGTAO's distribution:
// denser near C), at least 1 px, snapped to whole pixels; ξ ∈ [0, 1) is a per-pixel jitter.
//
// [choice] A tap's height is measured against the tangent plane, not along the slice: for a
// tap S with u = (S − C)/‖S − C‖, sin e = u·n̂ is its elevation above the tangent plane, and
// in the slice a direction at elevation e above the tangent line has u·n̂ = |n̂_p|·sin e. So
// each side keeps the largest sin e = u·n̂/|n̂_p| and its horizon is the tangent line raised by
// e: h₁ = n + π/2 − e₁, h₀ = n − π/2 + e₀ (neither past V, which C's visibility keeps open).
// For a tap on the slice line this is XeGTAO's horizon; a tap snapped off the line (up to
// half a pixel, which on a plane seen at a grazing angle turns its direction by tens of
// degrees) keeps the height it really has, so an open plane reads 1 at any angle (HBAO's
// taps need the same care, lib/hbao_core.glsl).
//
// A tap at distance ‖S − C‖ counts with the weight w = clamp((R − ‖S − C‖)/(f·R), 0, 1): 1
// within R − f·R, fading to 0 at R (XeGTAO's falloff range f); its sin e is scaled by w
// (toward the tangent plane). The paper's thickness heuristic, with τ ∈ [0, 1]: a tap below
// the current horizon pulls it down by τ of the way (0 = the plain maximum; higher = thin
// occluders shadow less of what lies behind them).

const float GTAO_PI = 3.14159265358979323846;
const float GTAO_HALF_PI = 1.57079632679489661923;

// Interleaved gradient noise (Jimenez 2014, the paper's own per-pixel noise): the step jitter
// ξ ∈ [0, 1). The slice rotation uses lib/noise.glsl's pixel_rotation.
float gtao_jitter(ivec2 px) {
    return fract(52.9829189 * fract(0.06711056 * float(px.x) + 0.00583715 * float(px.y)));
}

// Distance of step j (0-based) of N along a side, px: s_j·r′, s_j = ((j + ξ)/N)², ≥ 1 px.
float gtao_step_px(int j, int steps, float jitter, float r_px) {
    float s = (float(j) + jitter) / float(steps);
    return max(s * s * r_px, 1.0);
}

// The slice frame at C for the screen direction omega (unit): (n, |n̂_p|, cos n), with
// n the signed angle from V to n̂_p. V = −C/|C|; n̂ unit, facing the camera.
vec3 gtao_slice(vec3 V, vec3 n, vec2 omega) {
    vec3 dir = vec3(omega, 0.0);
    vec3 ortho = dir - dot(dir, V) * V;           // the slice's +ω side, ⟂ V
    vec3 axis = normalize(cross(ortho, V));       // the slice plane's normal
    vec3 n_p = n - axis * dot(n, axis);
    float len = length(n_p);
    float cos_n = len > 0.0 ? clamp(dot(n_p, V) / len, -1.0, 1.0) : 1.0;
    float angle = (dot(ortho, n_p) < 0.0 ? -1.0 : 1.0) * acos(cos_n);
    return vec3(angle, len, cos_n);
}

// The falloff weight of a tap at distance dist: 1 within R − f·R, 0 beyond R.
// falloff_mul = 1/(f·R) (a large number for f = 0: a hard edge at R).
float gtao_weight(float dist, float R, float falloff_mul) {
    return clamp((R - dist) * falloff_mul, 0.0, 1.0);
}

// A side's horizon height (the largest w·u·n̂ so far, 0 = the tangent plane) after one tap
// with height sin_e = u·n̂: above it, the new horizon; below it, τ of the way down (thickness).
float gtao_horizon(float h, float sin_e, float w, float thickness) {
    float s = w * sin_e;
    return s > h ? s : mix(h, s, thickness);
}

// ¼(cos n + 2h sin n − cos(2h − n)): one side's visible cosine lobe (the header's a).
float gtao_arc(float h, float n, float cos_n) {
    return 0.25 * (cos_n + 2.0 * h * sin(n) - cos(2.0 * h - n));
}

// (weighted visible, weighted open) lobe of one slice from its two sides' horizon heights
// (side −ω: s0, side +ω: s1, each a largest u·n̂), with slice = gtao_slice(...).
vec2 gtao_slice_visibility(float s0, float s1, vec3 slice) {
    float n = slice.x;
    float inv_len = slice.y > 0.0 ? 1.0 / slice.y : 0.0;
    float e0 = min(asin(clamp(s0 * inv_len, 0.0, 1.0)), GTAO_HALF_PI - n);
    float e1 = min(asin(clamp(s1 * inv_len, 0.0, 1.0)), GTAO_HALF_PI + n);
    float visible = gtao_arc(n - GTAO_HALF_PI + e0, n, slice.z);
    visible += gtao_arc(n + GTAO_HALF_PI - e1, n, slice.z);
    float open = slice.z + n * sin(n);
    return slice.y * vec2(visible, open);
}

// A from the sums over slices; finite and in [0, 1] (1 where nothing was open to measure, or
// where a non-finite sum leaves nothing to say: comparisons are false for NaN).
float gtao_resolve(vec2 sums, float contrast) {
    float V = sums.y > 0.0 ? sums.x / sums.y : 1.0;
    V = V > 0.0 ? min(V, 1.0) : (V <= 0.0 ? 0.0 : 1.0);
    float A = 1.0 - contrast * (1.0 - V);
    return A > 0.0 ? min(A, 1.0) : 0.0;
}
