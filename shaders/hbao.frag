#version 330 core
// Horizon-Based Ambient Occlusion (Bavoil, Sainz, Dimitrov 2008), raw estimate.
// Outputs (A, z_C) exactly as alchemy.frag does (z = 0 for sky), so bilateral.frag filters it
// unchanged, and the samples taken at this pixel (directions × steps marched).
#include "lib/depth.glsl"
#include "lib/frame.glsl"
#include "lib/hbao_core.glsl"

// HBAO_DIRECTIONS: N_d screen directions; HBAO_STEPS: N_s steps per direction at most.
#ifndef HBAO_DIRECTIONS
#define HBAO_DIRECTIONS 8
#endif
#ifndef HBAO_STEPS
#define HBAO_STEPS 4
#endif

// Pixel sizes below are of this frame: the table's "px at 720p" times height/720.
uniform sampler2D t_position;     // C, P: camera-space position, m; w = 1 geometry / 0 sky
uniform sampler2D t_normal;       // n̂: camera-space unit normal, |n̂| = 1
uniform ivec2 u_size_px;          // W×H, target size incl. guard band, px, ≥ 1
uniform vec4 u_proj_info;         // proj_info: projection terms (lib/depth.glsl), finite
uniform float u_proj_scale;       // proj_scale, px per m at unit distance: H/(2 tan(fovy/2)), > 0
uniform float u_R;                // R, radius of influence, m, [10⁻⁶, 10⁶]
uniform float u_inv_R2;           // 1/R², 1/m², > 0
uniform float u_angle_bias_rad;   // θ_b, angle bias, rad, [0, 80°]
uniform float u_attenuation;      // a, falloff W(r) = 1 − a·r²/R², [0, 1]
uniform float u_contrast;         // c, contrast, [0, 10]
uniform float u_max_radius_px;    // r′_max, clamp of the projected radius r′, px, ≥ 1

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
    // The radius on screen, clamped; N = min(N_s, r′) steps of r′/(N + 1) px (the SDK's).
    float r_px = min(u_proj_scale * u_R / d, u_max_radius_px);
    float steps = min(float(HBAO_STEPS), r_px);
    if (!(steps >= 1.0)) {
        return;  // under one step: too small to sample
    }
    float delta = r_px / (steps + 1.0);
    vec2 size = vec2(u_size_px);
    vec2 noise = hbao_noise(px);  // (rotation, jitter)
    float alpha = noise.x * HBAO_TWO_PI / float(HBAO_DIRECTIONS);
    float sum = 0.0;
    int taken = 0;
    for (int i = 0; i < HBAO_DIRECTIONS; ++i) {
        float theta = HBAO_TWO_PI * float(i) / float(HBAO_DIRECTIONS) + alpha;
        vec2 omega = vec2(cos(theta), sin(theta));
        // The jittered start and the step snap to whole pixels, as in the SDK; each tap then
        // reads one texel, and is measured against the tangent along its own offset.
        vec2 start = floor(noise.y * delta * omega + 0.5);
        vec2 stride = floor(delta * omega + 0.5);
        vec2 t_i = hbao_elevation(hbao_tangent(C, n_C, omega, size, u_proj_info));
        float sin_h = hbao_start_sin(t_i, u_angle_bias_rad);
        float ao = 0.0;
        for (int j = 1; j <= HBAO_STEPS; ++j) {
            if (float(j) > steps) {
                break;
            }
            ++taken;
            ivec2 Q = px + ivec2(start + float(j) * stride);
            if (off_frame(Q, u_size_px)) {
                continue;  // unoccluded: the guard band keeps this out of the picture
            }
            vec4 P = texelFetch(t_position, Q, 0);
            if (P.w == 0.0) {
                continue;  // sky
            }
            vec3 v = P.xyz - C;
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
        }
        sum += ao;
    }
    o_ao.x = hbao_resolve(sum, HBAO_DIRECTIONS, u_contrast, u_angle_bias_rad);
    o_spp = float(taken);
}
