#version 330 core
// Cross-bilateral reconstruction, one axis (docs/algorithms.md §2): run H, then V.
//   out(p) = [g₀·a(p) + Σ_{t=±1..±R} w(t)·a(p + t·h·e)] / [g₀ + Σ w(t)]
//   w(t) = g_s(t) · w_d(t) [· w_n(t)]
// w_d measures the tap's distance from the centre's tangent plane relative to the depth, so
// slanted planes blur fully while depth steps stay sharp. g₀ > 0 keeps the denominator
// positive, so SAO's +10⁻⁴ (which darkens a white plane by 10⁻⁴) is not needed.
#include "lib/depth.glsl"
#include "lib/finite.glsl"
#include "lib/frame.glsl"

#ifndef FILTER_RADIUS
#define FILTER_RADIUS 6
#endif

uniform sampler2D t_ao;             // (a, z): A to filter, [0, 1], and camera-space z, m (0 sky)
uniform sampler2D t_position;       // C: camera-space position, m; w = 0 for sky (centre only)
uniform sampler2D t_normal;         // n̂: camera-space unit normal, |n̂| = 1
uniform ivec2 u_size_px;            // W×H, target size, px, ≥ 1
uniform vec4 u_proj_info;           // proj_info: projection terms (lib/depth.glsl), finite
uniform ivec2 u_axis;               // e, the axis: (1, 0) horizontal or (0, 1) vertical
uniform int u_step;                 // h, px between taps, [1, 4]
uniform float u_edge_sharpness;     // E, edge sharpness, [0, 100]
uniform bool u_filter_normals;      // w_n: also weight by normal agreement, on/off
uniform float u_gauss[FILTER_RADIUS + 1];  // g_s(t), t = 0..R: Gaussian weights, sum to 1

out vec2 o_ao;  // (filtered A, z passed through)

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec2 az0 = texelFetch(t_ao, px, 0).rg;
    vec4 C4 = texelFetch(t_position, px, 0);
    // Sky passes through, and so does a centre whose z is NaN/Inf (there is no plane to
    // weight the taps against).
    if (FILTER_RADIUS == 0 || C4.w == 0.0 || !finite_in_front(C4.z)) {
        o_ao = az0;
        return;
    }
    float a0 = az0.x;
    vec2 size = vec2(u_size_px);
    vec3 C = C4.xyz;
    vec3 n_C = texelFetch(t_normal, px, 0).xyz;
    float inv_d = 1.0 / max(-C.z, 1e-30);
    // A tap Q on this axis lies at P = z_Q·ray(Q) (lib/depth.glsl), and ray(Q) is linear in
    // the tap offset, so n̂_C·P = z_Q·(a + t·b): one multiply-add per tap instead of a
    // rebuild of each tap's position (two divides and a dot product) in the loop that dominates
    // the filter's cost.
    float a = dot(n_C, position_from_z(gl_FragCoord.xy, size, 1.0, u_proj_info));
    vec2 dray = -2.0 * vec2(u_axis * u_step) / (size * u_proj_info.xy);
    float b = dot(n_C.xy, dray);
    float nC = dot(n_C, C);
    float sum = u_gauss[0] * a0;
    float wsum = u_gauss[0];
    for (int t = -FILTER_RADIUS; t <= FILTER_RADIUS; ++t) {
        if (t == 0) {
            continue;
        }
        ivec2 Q = px + u_axis * (t * u_step);
        if (off_frame(Q, u_size_px)) {
            continue;
        }
        vec2 az = texelFetch(t_ao, Q, 0).rg;
        if (!finite_in_front(az.y)) {
            continue;  // sky (z = 0), or a z that is NaN/Inf
        }
        float plane = abs(az.y * (a + float(t) * b) - nC) * inv_d;
        // Weights as "x > 0 ? x : 0", not max(0, x): GLSL leaves max() of a NaN undefined,
        // and a NaN normal (or E = 0 times an infinite distance) must give weight 0.
        float w_d = 1.0 - u_edge_sharpness * 100.0 * plane;
        float w = w_d > 0.0 ? u_gauss[abs(t)] * w_d : 0.0;
        if (u_filter_normals) {
            vec3 n_t = texelFetch(t_normal, Q, 0).xyz;
            float w_n = 1.0 - u_edge_sharpness * (1.0 - dot(n_t, n_C));
            w = w_n > 0.0 ? w * w_n : 0.0;
        }
        sum += w * az.x;
        wsum += w;
    }
    o_ao = vec2(clamp(sum / wsum, 0.0, 1.0), az0.y);
}
