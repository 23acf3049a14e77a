// Horizon-Based Ambient Occlusion (Bavoil, Sainz, Dimitrov 2008), as in NVIDIA's HBAO shader
// (DX10 SDK; nvpro gl_ssao), as pure functions: no uniforms, no samplers (docs/algorithms.md §4).
//
// For each of N_d screen directions ω_i, march N steps from the centre C; the horizon starts at
// the tangent angle t plus the angle bias θ_b, and every tap P above the horizon (within R)
// adds W(|P − C|)·(sin s − sin h), W(r) = 1 − a·r²/R², then raises the horizon to s:
//
//   A = clamp(1 − c/(1 − sin θ_b) · (1/N_d) · Σ_i ao_i, 0, 1)
//
// Angles are elevations above the image plane in camera space, positive toward the camera
// (z_C < 0, lib/depth.glsl). Taps snap to whole pixels, so tap j of direction i lies off the
// line ω_i by up to a pixel, and on a plane seen at a grazing angle the tangent's elevation
// turns by tens of degrees with the screen direction. So each tap's elevation s_j is measured
// against the tangent along its own offset, t_j, and moved into direction i's frame
// [choice]: s = s_j − t_j + t_i. A plane then gives A = 1 (to rounding) for any bias ≥ 0.

const float HBAO_TWO_PI = 6.28318530717958647692;

// Two numbers in [0, 1) per pixel for the rotation and the jitter: a 32-bit integer hash of
// the pixel (lowbias32, C. Wellons) in place of the SDK's 4×4 random texture [choice].
vec2 hbao_noise(ivec2 px) {
    uint h = (uint(px.x) * 73856093u) ^ (uint(px.y) * 19349663u);
    h ^= h >> 16;
    h *= 0x7feb352du;
    h ^= h >> 15;
    h *= 0x846ca68bu;
    h ^= h >> 16;
    return vec2(float(h & 0xffffu), float(h >> 16)) / 65536.0;
}

// Tangent vector at C (unit normal n̂) along the screen direction omega (unit, px): the line
// where the tangent plane meets the plane through the eye and that screen line, oriented so
// that it moves along +omega on screen. proj_info as in lib/depth.glsl. Exact, with no
// one-pixel finite difference, and finite for a plane seen edge-on.
vec3 hbao_tangent(vec3 C, vec3 n, vec2 omega, vec2 size_px, vec4 proj_info) {
    vec3 e = vec3(omega / (size_px * proj_info.xy), 0.0);  // the screen step at unit depth
    vec3 T = cross(n, cross(C, e));
    vec2 g = T.xy * (-C.z) + C.xy * T.z;  // the screen motion of C + ε·T (times C.z²)
    return dot(g, e.xy) < 0.0 ? -T : T;
}

// (cos, sin) of the elevation of v above the image plane: (|v.xy|, v.z)/|v|; (1, 0) for v = 0.
// Angles are added and subtracted as unit complex numbers below, so no tap needs a trig call.
vec2 hbao_elevation(vec3 v) {
    vec2 e = vec2(length(v.xy), v.z);
    float len = length(e);
    return len > 0.0 ? e / len : vec2(1.0, 0.0);
}

// sin h of the starting horizon: the tangent's elevation t_i (as (cos, sin)) plus the bias θ_b,
// capped at 90° (t_i + θ_b ∈ [−90°, 170°]; past 90° its cosine is negative).
float hbao_start_sin(vec2 t_i, float angle_bias) {
    float cos_h = t_i.x * cos(angle_bias) - t_i.y * sin(angle_bias);
    float sin_h = t_i.y * cos(angle_bias) + t_i.x * sin(angle_bias);
    return cos_h >= 0.0 ? sin_h : 1.0;
}

// sin(s_j − t_j + t_i), clamped to [−90°, 90°] where sin is monotone, from the (cos, sin)
// pairs of the three angles.
float hbao_shifted_sin(vec2 s_j, vec2 t_j, vec2 t_i) {
    vec2 rel = vec2(s_j.x * t_j.x + s_j.y * t_j.y, s_j.y * t_j.x - s_j.x * t_j.y);  // s_j − t_j
    vec2 s = vec2(rel.x * t_i.x - rel.y * t_i.y, rel.x * t_i.y + rel.y * t_i.x);  // + t_i
    return s.x >= 0.0 ? clamp(s.y, -1.0, 1.0) : sign(s.y);
}

// A from the sum over directions of ao_i; finite and in [0, 1].
float hbao_resolve(float sum, int directions, float contrast, float angle_bias) {
    float A = 1.0 - contrast / (1.0 - sin(angle_bias)) * sum / float(directions);
    return A > 0.0 ? min(A, 1.0) : 0.0;
}
