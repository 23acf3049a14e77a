// Depth and camera-space reconstruction (docs/algorithms.md §0).
//
// Conventions, stated once for every shader: camera space is right-handed and the camera looks
// down −z, so a visible point has z_C < 0 and distance d = −z_C > 0. Pixel centres are
// S = gl_FragCoord.xy (origin lower left, +0.5). proj_info = (P[0][0], P[1][1], P[2][0],
// P[2][1]) of the GL projection P (column-major P[col][row]).
//
// The G-buffer stores only z (R32F, 0 for sky; app/passes/gbuffer.py): every pass rebuilds a
// point from its pixel and z with position_from_z, as an engine reads its depth buffer.

// Camera-space z from a window depth value in [0, 1]; far <= 0 selects an infinite far plane.
float z_from_depth(float depth01, float near, float far) {
    if (far <= 0.0) {
        return -near / max(1.0 - depth01, 1e-30);
    }
    // f − d·(f − n) written as f·(1 − d) + d·n: the same value, but it stays ≥ n > 0 at d = 1
    // in float32 (f − (f − n) rounds to 0 when n ≪ f, e.g. n = 1e-4, f = 1e5: z = −inf).
    return -near * far / (far * (1.0 - depth01) + depth01 * near);
}

// Camera-space position of the surface point at pixel centre S with camera-space z:
//   X = −z·(ndc_x + P[2][0])/P[0][0], Y = −z·(ndc_y + P[2][1])/P[1][1], ndc = 2S/size − 1,
// which is linear in S: P(S, z) = z·(ray.xy·S + ray.zw, 1) with the pixel ray
//   ray = (−2/(W·P[0][0]), −2/(H·P[1][1]), (1 − P[2][0])/P[0][0], (1 − P[2][1])/P[1][1])
// from app/passes/gbuffer.py (pixel_ray, which also rebuilds points on the CPU with this same
// formula). Two multiply-adds and two multiplies per point, no divide: it runs once per tap.
vec3 position_from_z(vec2 S, float z, vec4 ray) {
    return vec3(z * (ray.xy * S + ray.zw), z);
}
