#version 330 core
// Depth-aware (joint bilateral) upsample of a half-resolution value to full resolution, for
// AO at ao_scale = 0.5 (Kopf et al. 2007's joint bilateral upsampling, with the bilateral
// filter's plane weight as the range term).
//   out(p) = Σ_q b(p, q)·w_d(p, q)·a(q) / Σ_q b(p, q)·w_d(p, q)
// over the 2×2 half-resolution pixels q around p; b = the bilinear weight of q at p's centre;
// w_d = max(0, 1 − E·100·|n̂_C·(P_q − C)|/d): the distance of q's surface point P_q (from the
// half-resolution G-buffer copy) from the tangent plane of p's point C (full-resolution
// G-buffer), relative to p's depth d, as in bilateral.frag. When every w_d is 0 (p lies on a
// surface that none of the four saw), p takes the value of the 3×3 neighbour whose point is
// closest to its tangent plane. u_mode = 1 always takes that one value (no blend: for the
// samples-per-pixel view). Convex weights: values in [0, 1] stay in [0, 1]. Points are rebuilt
// from their pixel and z (lib/depth.glsl).
//
// IO per full-resolution pixel, in 32-bit words: z (1); on geometry n̂ (1) and, for each of the
// 2×2, z (1) and the value (2); written: (value, z) (2). A pixel that falls back reads 10 more
// z and one more value.
#include "lib/depth.glsl"
#include "lib/finite.glsl"
#include "lib/normal.glsl"

uniform sampler2D t_value;       // a(q): half-resolution value in .r (A in [0, 1], or spp ≥ 0)
uniform sampler2D t_z_lo;        // z_q: half-resolution camera-space z (R32F), m; 0 for sky
uniform sampler2D t_z;           // z_C: full-resolution camera-space z (R32F), m; 0 for sky
uniform sampler2D t_normal;      // n̂_C: full-resolution normal, octahedral (lib/normal.glsl)
uniform ivec2 u_lo_size_px;      // ⌈W/2⌉×⌈H/2⌉, half-resolution size, px, ≥ 1
uniform vec4 u_lo_ray;           // pixel ray of the half-resolution frame (lib/depth.glsl)
uniform vec4 u_ray;              // pixel ray of the full-resolution frame (lib/depth.glsl)
uniform float u_edge_sharpness;  // E, the filter's edge sharpness, [0, 100]
uniform float u_sky_value;       // a on sky pixels: 1 for A, 0 for samples per pixel
uniform int u_mode;              // mode: 0 = joint bilateral blend, 1 = nearest plane only

out vec2 o_value;  // (value, full-resolution camera-space z; 0 for sky)

float plane_distance(ivec2 q, vec3 C, vec3 n_C, float inv_d) {
    float z = texelFetch(t_z_lo, q, 0).r;
    if (!finite_in_front(z)) {
        return FINITE_MAX;  // sky, or a z that is NaN/Inf: never a match
    }
    vec3 P = position_from_z(vec2(q) + 0.5, z, u_lo_ray);
    float t = abs(dot(n_C, P - C)) * inv_d;
    return finite_or(t, FINITE_MAX);  // NaN (a NaN normal) → no match
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float z_C = texelFetch(t_z, px, 0).r;
    if (!finite_in_front(z_C)) {
        o_value = vec2(u_sky_value, 0.0);
        return;
    }
    vec3 C = position_from_z(gl_FragCoord.xy, z_C, u_ray);
    vec3 n_C = oct_decode(texelFetch(t_normal, px, 0).rg);
    float inv_d = 1.0 / max(-C.z, 1e-30);
    ivec2 hi = u_lo_size_px - 1;
    // p's centre in half-resolution pixel units; the 2×2 neighbours and bilinear weights.
    vec2 u = (vec2(px) + 0.5) * 0.5 - 0.5;
    ivec2 base = ivec2(floor(u));
    vec2 f = u - vec2(base);
    float sum = 0.0;
    float wsum = 0.0;
    if (u_mode == 0) {
        for (int i = 0; i < 4; ++i) {
            ivec2 o = ivec2(i & 1, i >> 1);
            ivec2 q = clamp(base + o, ivec2(0), hi);
            float b = (o.x == 1 ? f.x : 1.0 - f.x) * (o.y == 1 ? f.y : 1.0 - f.y);
            float w_d = 1.0 - u_edge_sharpness * 100.0 * plane_distance(q, C, n_C, inv_d);
            float w = w_d > 0.0 ? b * w_d : 0.0;
            sum += w * texelFetch(t_value, q, 0).r;
            wsum += w;
        }
    }
    if (wsum > 1e-6) {
        o_value = vec2(sum / wsum, C.z);
        return;
    }
    // Fallback (and u_mode 1): the neighbour on p's tangent plane, from the 3×3 around the
    // half-resolution pixel that holds p.
    ivec2 home = clamp(px / 2, ivec2(0), hi);
    // home wins ties: a neighbour must be closer by 10⁻⁴ of the depth.
    ivec2 best = home;
    float best_t = plane_distance(home, C, n_C, inv_d);
    for (int i = 0; i < 9; ++i) {
        ivec2 q = clamp(home + ivec2(i % 3 - 1, i / 3 - 1), ivec2(0), hi);
        float t = plane_distance(q, C, n_C, inv_d);
        if (t + 1e-4 < best_t) {
            best_t = t;
            best = q;
        }
    }
    o_value = vec2(texelFetch(t_value, best, 0).r, C.z);
}
