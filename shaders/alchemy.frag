#version 330 core
// Alchemy ambient obscurance (McGuire, Osman, Bukowski, Hennessy, HPG 2011), raw estimate.
// Outputs (A, z_C): A in [0, 1] with the camera-space z packed beside it (0 for sky), so each
// bilateral tap costs one fetch (as SAO packs its depth key) — and the samples taken at this
// pixel (the LOD debug view).
//
// IO per pixel, in 32-bit words (app/passes/alchemy.py io_words counts them): z_C (1); where
// samples are taken, n̂ (1, octahedral) and one z per tap (n); written: (A, z) (2) and the
// samples taken (1). Every point is rebuilt from its pixel and z (lib/depth.glsl).
#include "lib/depth.glsl"
#include "lib/frame.glsl"
#include "lib/noise.glsl"
#include "lib/normal.glsl"
#include "lib/alchemy_core.glsl"

// SAMPLES: the paper's s, samples per pixel at full LOD (a one-letter macro would replace
// every identifier S). MAX_BANDS: LOD bands B; samples per band SPB = ceil(s / B).
// LOD: 1 = bands chosen per pixel from r′, 0 = every pixel takes s samples.
// K_IS_ONE: 1 when k = 1 (the talk's default), set by app/passes/alchemy.py: pow(x, 1) is x,
// and llvmpipe evaluates both sides of a uniform branch, so the variant leaves the pow out.
// RADIUS_CUTOFF: 1 = multiply each term by H(r − ‖v‖) (the earlier form); a define for the
// same reason as K_IS_ONE (a uniform switch would cost its compare on every tap regardless).
// FETCH_ONLY: 1 = the IO floor (aostudio bench --floor): the same fetches at the same taps
// and the same writes, with the estimator's arithmetic left out (the output is not AO).
#ifndef SAMPLES
#define SAMPLES 12
#endif
#ifndef MAX_BANDS
#define MAX_BANDS 3
#endif
#ifndef LOD
#define LOD 1
#endif
#ifndef K_IS_ONE
#define K_IS_ONE 0
#endif
#ifndef RADIUS_CUTOFF
#define RADIUS_CUTOFF 0
#endif
#ifndef FETCH_ONLY
#define FETCH_ONLY 0
#endif
#define SPB ((SAMPLES + MAX_BANDS - 1) / MAX_BANDS)

// Pixel sizes below are of this frame: the table's "px at 720p" times height/720.
uniform sampler2D t_z;            // z_C, z_i: camera-space z (R32F), m; < 0 geometry, 0 sky
uniform sampler2D t_normal;       // n̂: camera-space unit normal, octahedral (lib/normal.glsl)
uniform ivec2 u_size_px;          // W×H, target size incl. guard band, px, ≥ 1
uniform vec4 u_ray;               // pixel ray of position_from_z (lib/depth.glsl), finite
uniform float u_sigma;            // σ, strength, m (σ = π·u), [0, 2.5e8]
uniform float u_k;                // k, contrast exponent, [0.01, 100]
uniform float u_beta;             // β, bias as a fraction of the depth d, × d, [0, 1]
uniform float u_epsilon;          // ε, divide-by-zero guard, m², [0, 1e14]
uniform float u_r;                // r, world-space radius, m, (0, 1e9]
uniform float u_proj_scale;       // proj_scale, px per m at unit distance: H/(2 tan(fovy/2)), > 0
uniform float u_r_min_px;         // r′_min: below it no samples (LOD), px, ≥ 0
uniform float u_r_full_px;        // r′_full: all B bands from here (LOD), px, ≥ 1
uniform float u_r_max_px;         // r′_max: near-plane clamp of r′, px, ≥ 1
uniform int u_no_unroll;          // 0: hides the tap loop's bound from the compiler (below); any value ≥ 0 is the same loop
uniform float u_rotation;         // φ₀: a frame's offset added to every pixel's φ, rad, [0, 2π); 0 = none
// Per band count b = 1..B: the n_b-tap spiral's turn between taps Δ_b = 2π·τ_{n_b}/n_b as
// (cos Δ_b, sin Δ_b, cos Δ_b/2, sin Δ_b/2) (app/derived.py spiral_steps; lib/alchemy_core.glsl)
uniform vec4 u_spiral[MAX_BANDS];  // spiral steps, unit (cos, sin) pairs

layout(location = 0) out vec2 o_ao;
layout(location = 1) out float o_spp;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float z_C = texelFetch(t_z, px, 0).r;
    o_ao = vec2(1.0, z_C);
    o_spp = 0.0;
    if (!(z_C < 0.0)) {
        return;  // sky (z = 0), or no valid depth: unoccluded
    }
    float d = -z_C;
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
    float r_step = r_px / float(n);
    vec4 band = u_spiral[bands - 1];
    float phi = pixel_rotation(px) + u_rotation;
    vec2 dir = alchemy_spiral_start(vec2(cos(phi), sin(phi)), band);  // one sin and cos
#if FETCH_ONLY
    float sum = dot(texelFetch(t_normal, px, 0).rg, vec2(1.0));
#else
    vec3 n_C = oct_decode(texelFetch(t_normal, px, 0).rg);
    vec3 C = position_from_z(gl_FragCoord.xy, z_C, u_ray);
    float bias = z_C * u_beta;                                 // z_C·β = −β·d
    float r2 = u_r * u_r;                                      // H(r − ‖v‖) with RADIUS_CUTOFF
    float sum = 0.0;
#endif
    // The bound is SAMPLES + u_no_unroll (0), not SAMPLES: with a bound it can see, the
    // compiler unrolls the loop, and llvmpipe then runs all s taps of every pixel under a
    // mask, so the LOD's fewer taps far away saved nothing (SampleBuilding at 1280x720,
    // s = 12: 79 ms unrolled, 36 ms not). The break at n ends it; an unset uniform is 0.
    for (int i = 0; i < SAMPLES + u_no_unroll; ++i) {
        if (i >= n) {
            break;
        }
        vec2 q = floor(gl_FragCoord.xy + alchemy_tap_offset(i, r_step, dir));
        dir = alchemy_spiral_next(dir, band);
        ivec2 Q = ivec2(q);
        if (off_frame(Q, u_size_px)) {
            continue;  // unoccluded: the guard band keeps this out of the picture
        }
        float z = texelFetch(t_z, Q, 0).r;
#if FETCH_ONLY
        sum += z;
#else
        vec3 v = position_from_z(q + 0.5, z, u_ray) - C;
#if RADIUS_CUTOFF
        bool keep = z != 0.0 && dot(v, v) < r2;
#else
        bool keep = z != 0.0;  // a sky tap adds nothing
#endif
        sum += alchemy_term(v, n_C, bias, u_epsilon, keep);
#endif
    }
#if FETCH_ONLY
    o_ao.x = sum;
#else
    float A = mix(1.0, alchemy_resolve(sum, n, u_sigma, u_k, K_IS_ONE != 0), fade);
    o_ao.x = clamp(A, 0.0, 1.0);
#endif
    o_spp = float(n);
}
