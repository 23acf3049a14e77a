#version 330 core
// Cross-bilateral reconstruction, one axis (docs/algorithms.md §2): run H, then V.
//   out(p) = [g₀·a(p) + Σ_{t=±1..±R} w(t)·a(p + t·h·e)] / [g₀ + Σ w(t)]
//   w(t) = g_s(t) · w_d(t) [· w_n(t)]
// w_d measures the tap's distance from the centre's tangent plane relative to the depth, so
// slanted planes blur fully while depth steps stay sharp. g₀ > 0 keeps the denominator
// positive, so SAO's +10⁻⁴ (which darkens a white plane by 10⁻⁴) is not needed.
//
// IO per pixel and axis, in 32-bit words (app/passes/bilateral.py io_words counts them): the
// centre (a, z) (2); on geometry n̂ (1) and (a, z) per tap on the frame (2, + 1 for n̂_t with
// FILTER_NORMALS); written: (A, z) (2). The centre's z travels in the AO texel, so the filter
// reads no G-buffer depth at all.
#include "lib/depth.glsl"
#include "lib/finite.glsl"
#include "lib/frame.glsl"
#include "lib/normal.glsl"

// FILTER_RADIUS: R taps per side. FILTER_NORMALS: 1 = also weight by w_n (a define, not a
// uniform: llvmpipe runs both sides of a uniform branch, so a switched-off normal fetch would
// still cost a fetch per tap). FETCH_ONLY: 1 = the IO floor (aostudio bench --floor): the
// same fetches and writes, without the weights.
#ifndef FILTER_RADIUS
#define FILTER_RADIUS 6
#endif
#ifndef FILTER_NORMALS
#define FILTER_NORMALS 0
#endif
#ifndef FETCH_ONLY
#define FETCH_ONLY 0
#endif
// FILTER_GAUSS: g_s(t), t = 0..R, the Gaussian weights (they sum to 1 over both sides;
// app/derived.py gauss_weights is their home and app/passes/bilateral.py passes them in). A
// constant array, not a uniform one: llvmpipe reads a uniform array at a loop index with a
// gather on every tap (1.38x the IO floor against 1.20x as a constant, measured at 1280x720).
// This default is R = 6's (tests/test_shader_facts.py checks it).
#ifndef FILTER_GAUSS
#define FILTER_GAUSS float[](0.1112202, 0.107798314, 0.0981514821, 0.0839534116, 0.0674584614, 0.0509203181, 0.0361079124)
#endif

uniform sampler2D t_ao;             // (a, z): A to filter, [0, 1], and camera-space z, m (0 sky)
uniform sampler2D t_normal;         // n̂: camera-space unit normal, octahedral (lib/normal.glsl)
uniform ivec2 u_size_px;            // W×H, target size, px, ≥ 1
uniform vec4 u_ray;                 // pixel ray of position_from_z (lib/depth.glsl), finite
uniform ivec2 u_axis;               // e, the axis: (1, 0) horizontal or (0, 1) vertical
uniform int u_step;                 // h, px between taps, [1, 4]
uniform float u_edge_sharpness;     // E, edge sharpness, [0, 100]

out vec2 o_ao;  // (filtered A, z passed through)

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec2 az0 = texelFetch(t_ao, px, 0).rg;
    float z_C = az0.y;
    // Sky passes through, and so does a centre whose z is NaN/Inf (there is no plane to
    // weight the taps against).
    if (FILTER_RADIUS == 0 || !finite_in_front(z_C)) {
        o_ao = az0;
        return;
    }
    // Taps move along the axis only: Q = px + t·dq, on the frame where p + t·h is in
    // [0, length) along it.
    ivec2 dq = u_axis * u_step;
    int p_axis = px.x * u_axis.x + px.y * u_axis.y;
    int length_axis = u_size_px.x * u_axis.x + u_size_px.y * u_axis.y;
#if FETCH_ONLY
    float sum = dot(texelFetch(t_normal, px, 0).rg, vec2(1.0));
    for (int t = -FILTER_RADIUS; t <= FILTER_RADIUS; ++t) {
        if (t == 0 || off_line(p_axis + t * u_step, length_axis)) {
            continue;
        }
        vec2 az = texelFetch(t_ao, px + t * dq, 0).rg;
#if FILTER_NORMALS
        az += texelFetch(t_normal, px + t * dq, 0).rg;
#endif
        sum += az.x + az.y;
    }
    o_ao = vec2(sum, z_C);
#else
    vec3 n_C = oct_decode(texelFetch(t_normal, px, 0).rg);
    // A tap Q on this axis lies at P = z_Q·(ray(S + t·h·e), 1) (lib/depth.glsl), and ray is
    // linear in the tap offset, so the plane weight's 100·E·n̂_C·(P − C)/d_C is
    // z_Q·(a + t·b) − c: one multiply-add per tap, with 100·E/d_C folded into a, b and c.
    float k = u_edge_sharpness * 100.0 / max(-z_C, 1e-30);
    vec3 ray_C = vec3(u_ray.xy * gl_FragCoord.xy + u_ray.zw, 1.0);  // P(S, z) = z·ray_C
    float a = k * dot(n_C, ray_C);
    float b = k * dot(n_C.xy, u_ray.xy * vec2(dq));
    float c = z_C * a;  // 100·E·n̂_C·C/d_C
    const float GAUSS[FILTER_RADIUS + 1] = FILTER_GAUSS;
    float sum = GAUSS[0] * az0.x;
    float wsum = GAUSS[0];
    for (int t = -FILTER_RADIUS; t <= FILTER_RADIUS; ++t) {
        if (t == 0 || off_line(p_axis + t * u_step, length_axis)) {
            continue;
        }
        vec2 az = texelFetch(t_ao, px + t * dq, 0).rg;
        // Weights as "x > 0 ? x : 0", not max(0, x): GLSL leaves max() of a NaN undefined,
        // and a NaN normal (or E = 0 times an infinite distance) must give weight 0. Sky
        // (z = 0), NaN and +Inf fail z < 0; a tap at −Inf gets w_d = −Inf or NaN.
        float w_d = 1.0 - abs(az.y * (a + float(t) * b) - c);
        float w = (az.y < 0.0 && w_d > 0.0) ? GAUSS[abs(t)] * w_d : 0.0;
#if FILTER_NORMALS
        vec3 n_t = oct_decode(texelFetch(t_normal, px + t * dq, 0).rg);
        float w_n = 1.0 - u_edge_sharpness * (1.0 - dot(n_t, n_C));
        w = w_n > 0.0 ? w * w_n : 0.0;
#endif
        sum += w * az.x;
        wsum += w;
    }
    o_ao = vec2(clamp(sum / wsum, 0.0, 1.0), z_C);
#endif
}
