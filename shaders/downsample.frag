#version 330 core
// Half-resolution G-buffer copy for AO at ao_scale = 0.5. Each half-resolution pixel (i, j)
// takes ONE of the full-resolution texels (2i + {0, 1}, 2j + {0, 1}): on a checkerboard
// [choice], on (i + j) even the nearest to the camera, on odd the farthest, so across a depth
// edge both surfaces survive in every 2×2 neighbourhood of half-resolution pixels (the
// depth-aware upsample, upsample.frag, needs both to rebuild each side of the edge). Sky
// texels (w = 0) are taken only when the block holds no geometry; texels past the edge of an
// odd-sized full frame are skipped.
//
// The normal is copied; the position is moved along the chosen point's tangent plane onto the
// ray through the half-resolution pixel's centre (ray–plane intersection), so every shader's
// pixel ↔ camera-space mapping (lib/depth.glsl, the HBAO tangent along a screen offset)
// holds at half resolution, and a plane stays exactly a plane. Where that ray meets the plane
// at a grazing angle (depth more than 10 % off the point's), the point is kept as it is.
#include "lib/depth.glsl"
#include "lib/finite.glsl"
#include "lib/frame.glsl"

uniform sampler2D t_position;   // P: full-resolution camera-space position, m; w = 0 for sky
uniform sampler2D t_normal;     // n̂: full-resolution camera-space unit normal, |n̂| = 1
uniform ivec2 u_full_size_px;   // W×H, full-resolution size incl. guard band, px, ≥ 1
uniform ivec2 u_size_px;        // ⌈W/2⌉×⌈H/2⌉, half-resolution size, px, ≥ 1
uniform vec4 u_proj_info;       // proj_info of the half-resolution frame (lib/depth.glsl), finite

layout(location = 0) out vec4 o_position;
layout(location = 1) out vec4 o_normal;

void main() {
    ivec2 half_px = ivec2(gl_FragCoord.xy);
    bool nearest = ((half_px.x + half_px.y) & 1) == 0;
    ivec2 base = 2 * half_px;
    ivec2 best = base;
    float best_d = nearest ? FINITE_MAX : -1.0;
    bool found = false;
    for (int i = 0; i < 4; ++i) {
        ivec2 q = base + ivec2(i & 1, i >> 1);
        if (off_frame(q, u_full_size_px)) {
            continue;  // past the edge of an odd-sized frame
        }
        vec4 P = texelFetch(t_position, q, 0);
        float d = -P.z;
        if (P.w == 0.0 || !finite_in_front(P.z)) {
            continue;  // sky, or a z that is NaN/Inf: never chosen over geometry
        }
        if (nearest ? d < best_d : d > best_d) {
            best_d = d;
            best = q;
            found = true;
        }
    }
    if (!found) {
        best = min(base, u_full_size_px - 1);
    }
    vec4 P = texelFetch(t_position, best, 0);
    vec4 n = texelFetch(t_normal, best, 0);
    o_normal = n;
    o_position = P;
    if (!found) {
        return;
    }
    // The ray through this pixel's centre, at unit depth (z = −1), against P's tangent plane.
    vec3 ray = position_from_z(gl_FragCoord.xy, vec2(u_size_px), -1.0, u_proj_info);
    float t = dot(n.xyz, P.xyz) / dot(n.xyz, ray);  // the depth where the ray meets the plane
    if (t > 0.0 && abs(t + P.z) <= 0.1 * -P.z) {
        o_position = vec4(t * ray, P.w);
    }
}
