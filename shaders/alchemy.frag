#version 330 core
// Alchemy ambient obscurance (McGuire, Osman, Bukowski, Hennessy, HPG 2011), raw estimate.
// Outputs (A, z_C): A in [0, 1] with the camera-space z packed beside it (0 for sky), so each
// bilateral tap costs one fetch (as SAO packs its depth key) — and the samples taken at this
// pixel (the LOD debug view).
#include "lib/depth.glsl"
#include "lib/frame.glsl"
#include "lib/noise.glsl"
#include "lib/alchemy_core.glsl"

// SAMPLES: the paper's s, samples per pixel at full LOD (a one-letter macro would replace
// every identifier S). MAX_BANDS: LOD bands B; samples per band SPB = ceil(s / B).
// LOD: 1 = bands chosen per pixel from r′, 0 = every pixel takes s samples.
#ifndef SAMPLES
#define SAMPLES 12
#endif
#ifndef MAX_BANDS
#define MAX_BANDS 3
#endif
#ifndef LOD
#define LOD 1
#endif
#define SPB ((SAMPLES + MAX_BANDS - 1) / MAX_BANDS)

// Pixel sizes below are of this frame: the table's "px at 720p" times height/720.
uniform sampler2D t_position;     // C, P_i: camera-space position, m; w = 1 geometry / 0 sky
uniform sampler2D t_normal;       // n̂: camera-space unit normal, |n̂| = 1
uniform ivec2 u_size_px;          // W×H, target size incl. guard band, px, ≥ 1
uniform float u_sigma;            // σ, strength, m (σ = π·u), [0, 10⁶]
uniform float u_k;                // k, contrast exponent, [0.01, 100]
uniform float u_beta;             // β, bias as a fraction of the depth d, × d, [0, 1]
uniform float u_epsilon;          // ε, divide-by-zero guard, m², [0, 10¹²]
uniform float u_r;                // r, world-space radius, m, (0, 10⁶]
uniform bool u_radius_cutoff;     // H(r − ‖v‖): multiply each term by it, on/off
uniform float u_proj_scale;       // proj_scale, px per m at unit distance: H/(2 tan(fovy/2)), > 0
uniform float u_r_min_px;         // r′_min: below it no samples (LOD), px, ≥ 0
uniform float u_r_full_px;        // r′_full: all B bands from here (LOD), px, ≥ 1
uniform float u_r_max_px;         // r′_max: near-plane clamp of r′, px, ≥ 1
uniform float u_tau[MAX_BANDS];   // τ: spiral turns for n = min(s, b·SPB) taps, b = 1..B, > 0

layout(location = 0) out vec2 o_ao;
layout(location = 1) out float o_spp;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 C4 = texelFetch(t_position, px, 0);
    float d = -C4.z;
    o_ao = vec2(1.0, C4.w == 0.0 ? 0.0 : C4.z);
    o_spp = 0.0;
    if (C4.w == 0.0 || !(d > 0.0)) {
        return;  // sky, or no valid depth: unoccluded
    }
    vec3 C = C4.xyz;
    vec3 n_C = texelFetch(t_normal, px, 0).xyz;
    // r′ = proj_scale·r/d, clamped near the near plane (the talk's limitation slide).
    float r_px = min(u_proj_scale * u_r / d, u_r_max_px);
    if (!(r_px > 0.0)) {
        return;
    }
#if LOD
    if (r_px < u_r_min_px) {
        return;
    }
    float fade = clamp(r_px - u_r_min_px, 0.0, 1.0);
    int bands = clamp(int(ceil(float(MAX_BANDS) * r_px / u_r_full_px)), 1, MAX_BANDS);
#else
    float fade = 1.0;
    int bands = MAX_BANDS;
#endif
    int n = min(SAMPLES, bands * SPB);
    float tau = u_tau[bands - 1];
    float phi = pixel_rotation(px);
    float sum = 0.0;
    for (int i = 0; i < SAMPLES; ++i) {
        if (i >= n) {
            break;
        }
        vec2 offset = alchemy_tap_offset(i, n, tau, phi, r_px);
        ivec2 Q = ivec2(floor(gl_FragCoord.xy + offset));
        if (off_frame(Q, u_size_px)) {
            continue;  // unoccluded: the guard band keeps this out of the picture
        }
        vec4 P = texelFetch(t_position, Q, 0);
        if (P.w == 0.0) {
            continue;  // sky
        }
        sum += alchemy_term(P.xyz - C, n_C, C.z, u_beta, u_epsilon, u_radius_cutoff, u_r);
    }
    float A = mix(1.0, alchemy_resolve(sum, n, u_sigma, u_k), fade);
    o_ao.x = clamp(A, 0.0, 1.0);
    o_spp = float(n);
}
