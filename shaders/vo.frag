#version 330 core
// Volumetric Obscurance (Loos & Sloan, I3D 2010), line samples, raw estimate.
// Outputs (A, z_C) exactly as alchemy.frag does (z = 0 for sky), so bilateral.frag filters it
// unchanged, and the line samples taken at this pixel.
//
// IO per pixel, in 32-bit words (app/passes/vo.py io_words counts them): z_C (1); on geometry
// n̂ (1, octahedral) and one z per line sample on the frame; written: (A, z) (2) and the
// samples taken (1). Every point is rebuilt from its pixel and z (lib/depth.glsl).
#include "lib/depth.glsl"
#include "lib/frame.glsl"
#include "lib/noise.glsl"
#include "lib/normal.glsl"
#include "lib/vo_core.glsl"

// VO_SAMPLES: line samples per pixel, in symmetric pairs (u, −u); must be even.
#ifndef VO_SAMPLES
#define VO_SAMPLES 12
#endif
#define VO_HALF (VO_SAMPLES / 2)
// VO_DISK: the unit-disk points u_i, i < VO_HALF (app/passes/vo.py disk_samples is their home
// and passes them in): a constant array, as bilateral.frag's weights are, since llvmpipe reads
// a uniform array at a loop index with a gather per tap. This default is VO_SAMPLES = 12's
// (tests/test_shader_facts.py checks it).
#ifndef VO_DISK
#define VO_DISK vec2[](vec2(0.28867512941360474, 0.0), vec2(-0.1811874508857727, 0.4660162031650543), vec2(0.4759695529937744, 0.4360271096229553), vec2(-0.6849291920661926, 0.33794280886650085), vec2(0.0757128968834877, 0.8627094030380249), vec2(0.9192684888839722, 0.2676044702529907))
#endif
// FETCH_ONLY: 1 = the IO floor (aostudio bench --floor): the same fetches at the same taps
// and the same writes, with the line integrals left out (the output is not AO).
#ifndef FETCH_ONLY
#define FETCH_ONLY 0
#endif

uniform sampler2D t_z;            // z_C, z_Q: camera-space z (R32F), m; < 0 geometry, 0 sky
uniform sampler2D t_normal;       // n̂: camera-space unit normal, octahedral (lib/normal.glsl)
uniform ivec2 u_size_px;          // W×H, target size incl. guard band, px, ≥ 1
uniform vec4 u_proj_info;         // proj_info: projection terms (lib/depth.glsl), finite
uniform vec4 u_ray;               // pixel ray of position_from_z (lib/depth.glsl), finite
uniform float u_R;                // R, sphere radius, m, (0, 1e9]
uniform float u_lambda;           // λ, normal offset of the sphere's centre, × R, [0, 0.5]
uniform float u_contrast;         // c, strength: A = 1 − c·(VO − VO_p)/(1 − VO_p), [0, 10]
uniform bool u_pairs;             // pairs: an invalid sample's pair counts as plane, on/off
uniform float u_rotation;         // φ₀: a frame's offset added to every pixel's φ, rad, [0, 2π); 0 = none

layout(location = 0) out vec2 o_ao;
layout(location = 1) out float o_spp;

// The line sample whose disk point (camera space, relative to Ce) is offset_vs.
vec4 tap(vec3 offset_vs, vec3 Ce, vec3 C, vec3 n_C, vec2 size) {
    vec3 X = Ce + offset_vs;
    vec2 q = floor(vo_project(X, size, u_proj_info));
    ivec2 Q = ivec2(q);
    if (off_frame(Q, u_size_px)) {
        return vec4(0.0);  // counts nowhere: the guard band keeps this out of the picture
    }
    float z = texelFetch(t_z, Q, 0).r;
#if FETCH_ONLY
    return vec4(z, 0.0, 1.0, 0.0);
#else
    if (z != 0.0) {
        vec3 P = position_from_z(q + 0.5, z, u_ray);
        return vo_line(normalize(P), P, true, Ce, u_R, C, n_C);
    }
    // Sky: the ray through the pixel centre, anchored at its point nearest the sphere.
    vec3 omega = normalize(position_from_z(q + 0.5, -1.0, u_ray));
    return vo_line(omega, omega * dot(omega, Ce), false, Ce, u_R, C, n_C);
#endif
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float z_C = texelFetch(t_z, px, 0).r;
    o_ao = vec2(1.0, z_C);
    o_spp = 0.0;
    if (!(z_C < 0.0)) {
        return;  // sky (z = 0), or no valid depth: unoccluded
    }
    vec3 C = position_from_z(gl_FragCoord.xy, z_C, u_ray);
    vec3 n_C = oct_decode(texelFetch(t_normal, px, 0).rg);
    vec3 Ce = C + (u_lambda * u_R) * n_C;
    if (!(Ce.z < 0.0)) {
        return;  // the sphere's centre is behind the camera
    }
    vec2 size = vec2(u_size_px);
    float phi = pixel_rotation(px) + u_rotation;  // the same per-pixel rotation as Alchemy's
    float cos_phi = cos(phi);
    float sin_phi = sin(phi);
    float occupied = 0.0;
    float occupied_plane = 0.0;
    float total = 0.0;
    const vec2 DISK[VO_HALF] = VO_DISK;  // u_i, one per pair (−u_i the other), |u_i| ≤ 1
    for (int i = 0; i < VO_HALF; ++i) {
        vec2 u = vec2(cos_phi * DISK[i].x - sin_phi * DISK[i].y,
                      sin_phi * DISK[i].x + cos_phi * DISK[i].y);
        vec3 offset_vs = vec3(u_R * u, 0.0);
        vec4 a = tap(offset_vs, Ce, C, n_C, size);
        vec4 b = tap(-offset_vs, Ce, C, n_C, size);
        // Pair rejection [choice]: Loos & Sloan replace an invalid sample by the mirror of its
        // valid partner, 2h − o, so the pair sums to a plane's 2h (for λ = 0). Here both take
        // the tangent plane's value: the same pair sum there, and neutral for any λ.
#if !FETCH_ONLY
        if (u_pairs && (a.w != 0.0 || b.w != 0.0)) {
            a.x = a.y;
            b.x = b.y;
        }
        occupied_plane += a.y + b.y;
        total += a.z + b.z;
#endif
        occupied += a.x + b.x;
    }
#if FETCH_ONLY
    o_ao.x = occupied;
#else
    o_ao.x = vo_resolve(occupied, occupied_plane, total, u_contrast);
#endif
    o_spp = float(VO_SAMPLES);
}
