#version 330 core
// Ground-Truth Ambient Occlusion (Jimenez et al. 2016; Intel's XeGTAO), raw estimate: the
// formula is in lib/gtao_core.glsl. Outputs (A, z_C) exactly as alchemy.frag does (z = 0 for
// sky), so bilateral.frag filters it unchanged, and the taps taken at this pixel
// (slices × 2 sides × steps).
//
// IO per pixel, in 32-bit words (app/passes/gtao.py io_words counts them): z_C (1); where
// steps are taken, n̂ (1, octahedral) and one z per tap on the frame; written: (A, z) (2) and
// the taps taken (1). Every point is rebuilt from its pixel and z (lib/depth.glsl).
#include "lib/depth.glsl"
#include "lib/finite.glsl"
#include "lib/frame.glsl"
#include "lib/noise.glsl"
#include "lib/normal.glsl"
#include "lib/gtao_core.glsl"

// GTAO_SLICES: N_φ slices; GTAO_STEPS: N_s steps per side at most (fewer where r′ is small).
#ifndef GTAO_SLICES
#define GTAO_SLICES 3
#endif
#ifndef GTAO_STEPS
#define GTAO_STEPS 3
#endif
// FETCH_ONLY: 1 = the IO floor (aostudio bench --floor): the same fetches at the same taps
// and the same writes, with the horizon arithmetic left out (the output is not AO).
#ifndef FETCH_ONLY
#define FETCH_ONLY 0
#endif

// Pixel sizes below are of this frame: the table's "px at 720p" times height/720.
uniform sampler2D t_z;            // z_C, z_Q: camera-space z (R32F), m; < 0 geometry, 0 sky
uniform sampler2D t_normal;       // n̂: camera-space unit normal, octahedral (lib/normal.glsl)
uniform ivec2 u_size_px;          // W×H, target size incl. guard band, px, ≥ 1
uniform vec4 u_proj_info;         // proj_info: projection terms (lib/depth.glsl), finite
uniform vec4 u_ray;               // pixel ray of position_from_z (lib/depth.glsl), finite
uniform float u_proj_scale;       // proj_scale, px per m at unit distance: H/(2 tan(fovy/2)), > 0
uniform float u_R;                // R, radius, m, [1e-12, 1e9]
uniform float u_falloff_mul;      // 1/(f·R), f the falloff range (× R, ≥ 1e-6 here), 1/m, > 0
uniform float u_thickness;        // τ, thickness heuristic, [0, 1]
uniform float u_contrast;         // c, contrast, [0, 10]
uniform float u_max_radius_px;    // r′_max, clamp of the projected radius r′, px, ≥ 1
uniform int u_no_unroll;          // 0: hides the step loop's bound from the compiler (below); any value ≥ 0 is the same loop
uniform float u_rotation;         // φ₀: a frame's offset added to every pixel's slice angle, rad, [0, 2π); 0 = none

layout(location = 0) out vec2 o_ao;
layout(location = 1) out float o_spp;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float z_C = texelFetch(t_z, px, 0).r;
    float d = -z_C;
    o_ao = vec2(1.0, z_C);
    o_spp = 0.0;
    if (!finite_in_front(z_C)) {
        o_ao.y = finite_or(z_C, 0.0);
        return;  // sky (z = 0), or no valid depth: unoccluded
    }
    // The radius on screen, clamped; N = min(N_s, r′) steps per side, as HBAO's: the steps
    // follow the projected radius, so a far pixel takes fewer.
    float r_px = min(u_proj_scale * u_R / d, u_max_radius_px);
    if (!(r_px >= 1.0)) {
        return;  // under one pixel: too small to sample
    }
    int steps = int(min(float(GTAO_STEPS), r_px));
    vec3 C = position_from_z(gl_FragCoord.xy, z_C, u_ray);
    vec3 V = normalize(-C);
#if FETCH_ONLY
    float sum = dot(texelFetch(t_normal, px, 0).rg, vec2(1.0));
#else
    vec3 n = oct_decode(texelFetch(t_normal, px, 0).rg);
    vec2 sums = vec2(0.0);  // Σ |n̂_p|·a, Σ |n̂_p|·open
#endif
    float phi0 = pixel_rotation(px) + u_rotation;
    float jitter = gtao_jitter(px);
    int taken = 0;
    for (int i = 0; i < GTAO_SLICES; ++i) {
        float phi = phi0 + GTAO_PI * float(i) / float(GTAO_SLICES);
        vec2 omega = vec2(cos(phi), sin(phi));
#if !FETCH_ONLY
        vec3 slice = gtao_slice(V, n, omega);
        float h0 = 0.0;  // the horizon heights on the −ω and +ω sides: the tangent plane
        float h1 = 0.0;
#endif
        // GTAO_STEPS + u_no_unroll (0), as alchemy.frag's taps: an unrolled loop would take
        // every step of every pixel under a mask on llvmpipe, however few the radius allows.
        for (int j = 0; j < GTAO_STEPS + u_no_unroll; ++j) {
            if (j >= steps) {
                break;
            }
            // One offset for both sides, so they are exact mirrors.
            vec2 offset = floor(gtao_step_px(j, steps, jitter, r_px) * omega + 0.5);
            for (int side = 0; side < 2; ++side) {
                ++taken;
                ivec2 Q = px + ivec2(side == 0 ? -offset : offset);
                if (off_frame(Q, u_size_px)) {
                    continue;  // unoccluded: the guard band keeps this out of the picture
                }
                float z = texelFetch(t_z, Q, 0).r;
#if FETCH_ONLY
                sum += z;
#else
                if (!finite_in_front(z)) {
                    continue;  // sky, or no valid depth: no horizon there
                }
                vec3 v = position_from_z(vec2(Q) + 0.5, z, u_ray) - C;
                float dist = length(v);
                if (!(dist > 0.0 && dist < FINITE_MAX)) {
                    continue;  // C itself, or out of float range
                }
                float w = gtao_weight(dist, u_R, u_falloff_mul);
                float sin_e = dot(v, n) / dist;  // the tap's height above the tangent plane
                if (side == 0) {
                    h0 = gtao_horizon(h0, sin_e, w, u_thickness);
                } else {
                    h1 = gtao_horizon(h1, sin_e, w, u_thickness);
                }
#endif
            }
        }
#if !FETCH_ONLY
        sums += gtao_slice_visibility(h0, h1, slice);
#endif
    }
#if FETCH_ONLY
    o_ao.x = sum;
#else
    o_ao.x = gtao_resolve(sums, u_contrast);
#endif
    o_spp = float(taken);
}
