#version 330 core
// G-buffer, lean as an engine has it: camera-space z in one R32F channel (< 0 where there is
// geometry, 0 for sky: the clear value) and the camera-space unit normal, octahedral in one
// RG16 word (lib/normal.glsl). The AO, filter and resampling passes read only these, and
// rebuild each point from its pixel and z (lib/depth.glsl's position_from_z).
#include "lib/depth.glsl"
#include "lib/finite.glsl"
#include "lib/normal.glsl"

// NORMALS: 0 = face (geometric, from screen derivatives of the position), 1 = interpolated.
#ifndef NORMALS
#define NORMALS 0
#endif
// DEPTH_MODE: where the stored z comes from. 0 = linear camera-space z in float32 (exact);
// 1 = window depth as float32; 2 = window depth quantised to 24 bits; 3 = to 16 bits.
// moderngl cannot create 16-bit or float depth attachments, so 1–3 are emulated by
// quantising gl_FragCoord.z here and reconstructing z from it; the depth test itself always
// uses the 24-bit attachment. The round-off the AO sees is what a real buffer would give.
#ifndef DEPTH_MODE
#define DEPTH_MODE 0
#endif
// ALPHA_MASK: 1 for glTF alphaMode MASK materials (alpha-tested cards).
#ifndef ALPHA_MASK
#define ALPHA_MASK 0
#endif

uniform float u_near;             // n, near plane distance, m, > 0
uniform float u_far;              // f, far plane distance, m, > n; ≤ 0 = infinite
uniform sampler2D t_alpha;        // α(uv): base-colour alpha in R, glTF uv space, [0, 1]
uniform float u_alpha_factor;     // baseColorFactor.a, alpha multiplier, [0, 1]
uniform float u_alpha_cutoff;     // alphaCutoff: alpha below it is discarded, [0, 1]

in vec3 v_position_vs;
in vec3 v_normal_vs;
in vec2 v_uv;

layout(location = 0) out float o_z;      // z_C, m, < 0 (R32F)
layout(location = 1) out vec2 o_normal;  // n̂, octahedral (RG16 UNORM)

float stored_z() {
#if DEPTH_MODE == 0
    return v_position_vs.z;
#else
    float d = gl_FragCoord.z;
#if DEPTH_MODE == 2
    d = floor(d * 16777215.0 + 0.5) / 16777215.0;
#elif DEPTH_MODE == 3
    d = floor(d * 65535.0 + 0.5) / 65535.0;
#endif
    return z_from_depth(d, u_near, u_far);
#endif
}

void main() {
#if ALPHA_MASK
    if (texture(t_alpha, v_uv).r * u_alpha_factor < u_alpha_cutoff) {
        discard;
    }
#endif
    vec3 face = cross(dFdx(v_position_vs), dFdy(v_position_vs));
    float face_len = length(face);
    vec3 interp = gl_FrontFacing ? v_normal_vs : -v_normal_vs;
    float interp_len = length(interp);
#if NORMALS == 0
    // Screen derivatives give the plane's normal, always on the camera's side.
    vec3 n = face_len > 1e-30 ? face / face_len
           : (interp_len > 1e-30 ? interp / interp_len : vec3(0.0, 0.0, 1.0));
#else
    vec3 n = interp_len > 1e-30 ? interp / interp_len
           : (face_len > 1e-30 ? face / face_len : vec3(0.0, 0.0, 1.0));
#endif
    if (!is_finite(n)) {
        n = vec3(0.0, 0.0, 1.0);
    }
#if NORMALS == 0
    // Face the camera whatever the derivatives' orientation: on a 1-px target llvmpipe's
    // dFdx/dFdy have the opposite sign, which would turn the normal away from the eye.
    if (dot(n, v_position_vs) > 0.0) {
        n = -n;
    }
#endif
    o_z = min(stored_z(), -1e-30);  // never 0, the sky's value
    o_normal = oct_encode(n);
}
