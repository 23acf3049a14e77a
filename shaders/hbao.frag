#version 330 core
// Horizon-Based Ambient Occlusion (Bavoil, Sainz, Dimitrov 2008), raw estimate.
// Outputs (A, z_C) exactly as alchemy.frag does (z = 0 for sky), so bilateral.frag filters it
// unchanged, and the samples taken at this pixel (directions × steps marched).
//
// IO per pixel, in 32-bit words (app/passes/hbao.py io_words counts them): z_C (1); where
// steps are taken, n̂ (1, octahedral) and one z per step on the frame; written: (A, z) (2) and
// the samples taken (1). Every point is rebuilt from its pixel and z (lib/depth.glsl).
#include "lib/depth.glsl"
#include "lib/frame.glsl"
#include "lib/normal.glsl"
#include "lib/hbao_core.glsl"
#include "lib/noise.glsl"

// HBAO_DIRECTIONS: N_d screen directions; HBAO_STEPS: N_s steps per direction at most.
#ifndef HBAO_DIRECTIONS
#define HBAO_DIRECTIONS 8
#endif
#ifndef HBAO_STEPS
#define HBAO_STEPS 4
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
uniform float u_R;                // R, radius of influence, m, [1e-12, 1e9]
uniform float u_inv_R2;           // 1/R², 1/m², > 0
uniform float u_angle_bias_rad;   // θ_b, angle bias, rad, [0, 80°]
uniform float u_attenuation;      // a, falloff W(r) = 1 − a·r²/R², [0, 1]
uniform float u_contrast;         // c, contrast, [0, 10]
uniform float u_max_radius_px;    // r′_max, clamp of the projected radius r′, px, ≥ 1
uniform int u_no_unroll;          // 0: hides the step loop's bound from the compiler (below); any value ≥ 0 is the same loop
uniform float u_rotation;         // φ₀: a frame's offset added to every pixel's α, rad, [0, 2π); 0 = none

layout(location = 0) out vec2 o_ao;
layout(location = 1) out float o_spp;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float z_C = texelFetch(t_z, px, 0).r;
    float d = -z_C;
    o_ao = vec2(1.0, z_C);
    o_spp = 0.0;
    if (!(z_C < 0.0)) {
        return;  // sky (z = 0), or no valid depth: unoccluded
    }
    // The radius on screen, clamped; N = min(N_s, r′) steps of r′/(N + 1) px (the SDK's).
    float r_px = min(u_proj_scale * u_R / d, u_max_radius_px);
    float steps = min(float(HBAO_STEPS), r_px);
    if (!(steps >= 1.0)) {
        return;  // under one step: too small to sample
    }
    float delta = r_px / (steps + 1.0);
    vec3 C = position_from_z(gl_FragCoord.xy, z_C, u_ray);
#if FETCH_ONLY
    float sum = dot(texelFetch(t_normal, px, 0).rg, vec2(1.0));
#else
    vec3 n_C = oct_decode(texelFetch(t_normal, px, 0).rg);
    float sum = 0.0;
#endif
    vec2 size = vec2(u_size_px);
    vec2 noise = hbao_noise(px);  // (rotation, jitter)
    // The pattern turns with the frame like the others' (lib/noise.glsl); the jitter stays.
    float alpha = noise.x * HBAO_TWO_PI / float(HBAO_DIRECTIONS) + u_rotation + frame_rotation();
    int taken = 0;
    for (int i = 0; i < HBAO_DIRECTIONS; ++i) {
        float theta = HBAO_TWO_PI * float(i) / float(HBAO_DIRECTIONS) + alpha;
        vec2 omega = vec2(cos(theta), sin(theta));
        // The jittered start and the step snap to whole pixels, as in the SDK; each tap then
        // reads one texel, and is measured against the tangent along its own offset.
        vec2 start = floor(noise.y * delta * omega + 0.5);
        vec2 stride = floor(delta * omega + 0.5);
#if !FETCH_ONLY
        vec2 t_i = hbao_elevation(hbao_tangent(C, n_C, omega, size, u_proj_info));
        float sin_h = hbao_start_sin(t_i, u_angle_bias_rad);
#endif
        float ao = 0.0;
        // HBAO_STEPS + u_no_unroll (0), as alchemy.frag's taps: an unrolled loop would take
        // every step of every pixel under a mask on llvmpipe, however few the radius allows.
        for (int j = 1; j <= HBAO_STEPS + u_no_unroll; ++j) {
            if (float(j) > steps) {
                break;
            }
            ++taken;
            ivec2 Q = px + ivec2(start + float(j) * stride);
            if (off_frame(Q, u_size_px)) {
                continue;  // unoccluded: the guard band keeps this out of the picture
            }
            float z = texelFetch(t_z, Q, 0).r;
#if FETCH_ONLY
            ao += z;
#else
            if (z == 0.0) {
                continue;  // sky
            }
            vec3 v = position_from_z(vec2(Q) + 0.5, z, u_ray) - C;
            float vv = dot(v, v);
            if (!(vv < u_R * u_R) || !(vv > 0.0)) {
                continue;  // outside the radius of influence, or C itself
            }
            vec2 t_j = hbao_elevation(hbao_tangent(C, n_C, vec2(Q - px), size, u_proj_info));
            float sin_s = hbao_shifted_sin(hbao_elevation(v), t_j, t_i);
            if (sin_s > sin_h) {
                ao += (1.0 - u_attenuation * vv * u_inv_R2) * (sin_s - sin_h);
                sin_h = sin_s;
            }
#endif
        }
        sum += ao;
    }
#if FETCH_ONLY
    o_ao.x = sum;
#else
    o_ao.x = hbao_resolve(sum, HBAO_DIRECTIONS, u_contrast, u_angle_bias_rad);
#endif
    o_spp = float(taken);
}
