#version 330 core
// Half-resolution G-buffer copy for AO at ao_scale = 0.5. Each half-resolution pixel (i, j)
// takes ONE of the full-resolution texels (2i + {0, 1}, 2j + {0, 1}): on a checkerboard
// [choice], on (i + j) even the nearest to the camera, on odd the farthest, so across a depth
// edge both surfaces survive in every 2×2 neighbourhood of half-resolution pixels (the
// depth-aware upsample, upsample.frag, needs both to rebuild each side of the edge). Sky
// texels (z = 0) are taken only when the block holds no geometry; texels past the edge of an
// odd-sized full frame are skipped.
//
// The normal is copied (its encoded bits); the point is moved along the chosen point's
// tangent plane onto the ray through the half-resolution pixel's centre (ray–plane
// intersection), and its z stored, so every shader's pixel ↔ camera-space mapping
// (lib/depth.glsl, the HBAO tangent along a screen offset) holds at half resolution, and a
// plane stays exactly a plane. Where that ray meets the plane at a grazing angle (depth more
// than 10 % off the point's), the point's own z is kept, on the half-resolution pixel's ray.
//
// IO per half-resolution pixel, in 32-bit words: the z of the 2×2 block (4, fewer past an odd
// edge), the chosen normal (1); written: z and normal (2).
#include "lib/depth.glsl"
#include "lib/finite.glsl"
#include "lib/frame.glsl"
#include "lib/normal.glsl"

uniform sampler2D t_z;          // z: full-resolution camera-space z (R32F), m; 0 for sky
uniform sampler2D t_normal;     // n̂: full-resolution normal, octahedral (lib/normal.glsl)
uniform ivec2 u_full_size_px;   // W×H, full-resolution size incl. guard band, px, ≥ 1
uniform vec4 u_full_ray;        // pixel ray of the full-resolution frame (lib/depth.glsl)
uniform vec4 u_ray;             // pixel ray of the half-resolution frame (lib/depth.glsl)

layout(location = 0) out float o_z;      // z of the copied point, m; 0 for sky
layout(location = 1) out vec2 o_normal;  // n̂, octahedral, copied

void main() {
    ivec2 half_px = ivec2(gl_FragCoord.xy);
    bool nearest = ((half_px.x + half_px.y) & 1) == 0;
    ivec2 base = 2 * half_px;
    ivec2 best = base;
    float best_d = nearest ? FINITE_MAX : -1.0;
    float base_z = 0.0;
    bool found = false;
    for (int i = 0; i < 4; ++i) {
        ivec2 q = base + ivec2(i & 1, i >> 1);
        if (off_frame(q, u_full_size_px)) {
            continue;  // past the edge of an odd-sized frame
        }
        float z = texelFetch(t_z, q, 0).r;
        if (i == 0) {
            base_z = z;
        }
        float d = -z;
        if (!finite_in_front(z)) {
            continue;  // sky, or a z that is NaN/Inf: never chosen over geometry
        }
        if (nearest ? d < best_d : d > best_d) {
            best_d = d;
            best = q;
            found = true;
        }
    }
    vec2 e = texelFetch(t_normal, best, 0).rg;
    o_normal = e;
    if (!found) {
        o_z = base_z;  // the block's first texel (sky, or what the G-buffer held there)
        return;
    }
    float z = -best_d;
    vec3 n = oct_decode(e);
    vec3 P = position_from_z(vec2(best) + 0.5, z, u_full_ray);
    // The ray through this pixel's centre, at unit depth (z = −1), against P's tangent plane.
    vec3 ray = position_from_z(gl_FragCoord.xy, -1.0, u_ray);
    float t = dot(n, P) / dot(n, ray);  // the depth where the ray meets the plane
    o_z = (t > 0.0 && abs(t + z) <= 0.1 * -z) ? -t : z;
}
