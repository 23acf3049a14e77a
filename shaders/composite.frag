#version 330 core
// The views: environment only, raw AO, filtered AO, lit (environment × filtered AO), samples
// per pixel (shader LOD) and the full frame with the guard band and its crop rectangle.
// Output is sRGB-encoded RGBA8.

// View ids and the LOD palette: app/passes/composite.py (VIEWS, LOD_PALETTE) is their home and
// passes them in as these defines; the defaults here let the file compile alone, and
// tests/test_shader_facts.py fails if they drift from the Python.
#ifndef VIEW_ENV
#define VIEW_ENV 0
#endif
#ifndef VIEW_RAW
#define VIEW_RAW 1
#endif
#ifndef VIEW_FILTERED
#define VIEW_FILTERED 2
#endif
#ifndef VIEW_LIT
#define VIEW_LIT 3
#endif
#ifndef VIEW_LOD
#define VIEW_LOD 4
#endif
#ifndef VIEW_FULL
#define VIEW_FULL 5
#endif
// Linear RGB, one colour per band count (as on the talk's Shader LOD slide).
const vec3 LOD_PALETTE_DEFAULT[] = vec3[](
    vec3(0.10, 0.30, 0.90), vec3(0.10, 0.75, 0.25), vec3(0.95, 0.85, 0.10),
    vec3(0.95, 0.35, 0.10), vec3(0.85, 0.10, 0.60), vec3(0.55, 0.20, 0.95),
    vec3(0.10, 0.85, 0.85), vec3(1.00, 1.00, 1.00));
#ifndef LOD_PALETTE
#define LOD_PALETTE LOD_PALETTE_DEFAULT
#endif
// A view id compiles that view alone (app/passes/composite.py passes the view it draws): the
// compiler then drops what the other views read and compute, 1.5–5× less work per pixel on
// llvmpipe. −1 picks the view at run time from u_view.
#ifndef STATIC_VIEW
#define STATIC_VIEW -1
#endif
// The lit views' environment term L = ρ·mix(L_g, L_s, w) depends on A not at all, and on the
// G-buffer only through the blend weight w = ½ + ½·n_y of the world normal. ENV_WEIGHT: 1 =
// write w itself (R32F the size of the frame, guard band included; −1 on sky), which
// app/passes/composite.py keeps per G-buffer. ENV_FROM_TEXTURE: 1 = the lit views read w from
// t_env instead of rebuilding it from the normal (the GUI while σ is dragged): the same
// floats through the same arithmetic, so the same image (tests/test_composite.py), for under
// half the work.
#ifndef ENV_WEIGHT
#define ENV_WEIGHT 0
#endif
// EXTRA_VIEW_1..3: more views of the same size drawn by the same pass into colour attachments
// 1..3 (STATIC_VIEW goes to attachment 0; −1 = none). The GUI composites the views on screen in
// one pass: the fetches they share are made once, and there is one draw instead of several.
#ifndef EXTRA_VIEW_1
#define EXTRA_VIEW_1 -1
#endif
#ifndef EXTRA_VIEW_2
#define EXTRA_VIEW_2 -1
#endif
#ifndef EXTRA_VIEW_3
#define EXTRA_VIEW_3 -1
#endif
#ifndef ENV_FROM_TEXTURE
#define ENV_FROM_TEXTURE 0
#endif
#include "lib/normal.glsl"

uniform sampler2D t_ao_raw;        // A_raw: A before the filter, [0, 1]
uniform sampler2D t_ao_filtered;   // A: A after the bilateral filter, [0, 1]
uniform sampler2D t_z;             // z: camera-space z (R32F), m; 0 for sky
uniform sampler2D t_normal;        // n̂: camera-space unit normal, octahedral (lib/normal.glsl)
uniform sampler2D t_spp;           // spp: samples taken per pixel, [0, s]
uniform sampler2D t_env;           // w: ENV_WEIGHT's output, [0, 1] on geometry, −1 on sky
uniform int u_view;                // view: one of the VIEW_* ids above (if STATIC_VIEW is −1)
uniform ivec2 u_offset_px;         // (g, g): output pixel p reads p + g, px, ≥ 0 (0 for VIEW_FULL)
uniform ivec2 u_full_size_px;      // W×H, size incl. guard band, px, ≥ 1
uniform int u_crop_px;             // g, guard band for VIEW_FULL's crop rectangle, px, ≥ 0
uniform mat3 u_camera_to_world;    // Vᵀ: camera-space normals → world (+Y up), a rotation
uniform float u_albedo;            // ρ, albedo, [0, 1]
uniform int u_spb;                 // s/B, samples per band, for the LOD palette, [1, 96]
uniform vec3 u_sky;                // L_s, sky radiance (upper hemisphere), linear RGB, ≥ 0
uniform vec3 u_ground;             // L_g, ground radiance (lower hemisphere), linear RGB, ≥ 0
uniform vec3 u_background;         // L_bg, sky pixels' colour in the lit views, linear RGB, [0, 1]

layout(location = 0) out vec4 o_colour;
#if EXTRA_VIEW_1 >= 0
layout(location = 1) out vec4 o_colour_1;
#endif
#if EXTRA_VIEW_2 >= 0
layout(location = 2) out vec4 o_colour_2;
#endif
#if EXTRA_VIEW_3 >= 0
layout(location = 3) out vec4 o_colour_3;
#endif

// sRGB encoding, 12.92·c below 0.0031308, else 1.055·c^(1/2.4) − 0.055, with the power as a
// degree-6 polynomial in t = c^(1/4) (two square roots), fitted on [0.0031308, 1]: within
// 0.003 of an 8-bit step of the exact curve in float32, so a byte differs from the exactly
// rounded one only for values within that of a rounding boundary (1 in 10⁴). pow() is a log
// and an exp on llvmpipe; this cut the composite of three views by 15 % there.
vec3 srgb_encode(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    vec3 t = sqrt(sqrt(c));
    vec3 p = vec3(0.05033426731824875);
    p = p * t - 0.249007910490036;
    p = p * t + 0.5485274195671082;
    p = p * t - 0.7655337452888489;
    p = p * t + 1.3279659748077393;
    p = p * t + 0.14799678325653076;
    p = p * t - 0.060281991958618164;
    return mix(12.92 * c, p, step(0.0031308, c));
}

// Irradiance/π from a sky-over-ground hemisphere environment for world normal n:
// E/π = (L_s + L_g)/2 + (L_s − L_g)/2 · n_y (exact for two uniform hemispheres), as the blend
// mix(L_g, L_s, w) with the weight w = ½ + ½·n_y.
float environment_weight(vec3 n_ws) {
    return 0.5 + 0.5 * clamp(n_ws.y, -1.0, 1.0);
}

// 0 samples black, then the colour of the band count that takes spp samples.
vec3 lod_colour(float spp) {
    const vec3 PALETTE[] = LOD_PALETTE;
    if (spp < 0.5) {
        return vec3(0.0);
    }
    int band = clamp(int(ceil(spp / float(max(u_spb, 1)))) - 1, 0, PALETTE.length() - 1);
    return PALETTE[band];
}

// The sRGB colour of one view at px, from what main fetched (a constant view folds the rest).
vec4 view_colour(int view, ivec2 px, bool sky, float a_raw, float a_f, vec3 env) {
    vec3 c;
    if (view == VIEW_RAW) {
        c = vec3(a_raw);
    } else if (view == VIEW_FILTERED) {
        c = vec3(a_f);
    } else if (view == VIEW_LOD) {
        c = sky ? vec3(0.0) : lod_colour(texelFetch(t_spp, px, 0).r);
    } else if (view == VIEW_ENV) {
        c = sky ? u_background : env;
    } else {
        c = sky ? u_background : env * a_f;
    }
    if (view == VIEW_FULL && u_crop_px > 0) {
        // The crop rectangle: 2 px just outside the displayed region [g, size − g).
        ivec2 lo = ivec2(u_crop_px);
        ivec2 hi = u_full_size_px - ivec2(u_crop_px);  // exclusive
        bool in_outer = all(greaterThanEqual(px, lo - 2)) && all(lessThan(px, hi + 2));
        bool in_inner = all(greaterThanEqual(px, lo)) && all(lessThan(px, hi));
        if (in_outer && !in_inner) {
            c = vec3(0.15, 0.35, 1.0);
        }
    }
    return vec4(srgb_encode(c), 1.0);
}

void main() {
    int view = STATIC_VIEW >= 0 ? STATIC_VIEW : u_view;
    ivec2 px = ivec2(gl_FragCoord.xy) + u_offset_px;
#if ENV_FROM_TEXTURE
    float w = texelFetch(t_env, px, 0).r;
    bool sky = w < 0.0;
#else
    bool sky = texelFetch(t_z, px, 0).r == 0.0;
    float w = environment_weight(
        normalize(u_camera_to_world * oct_decode(texelFetch(t_normal, px, 0).rg)));
#endif
#if ENV_WEIGHT
    o_colour = vec4(sky ? -1.0 : w);
    return;
#endif
    vec3 env = u_albedo * mix(u_ground, u_sky, w);
    float a_raw = texelFetch(t_ao_raw, px, 0).r;
    float a_f = texelFetch(t_ao_filtered, px, 0).r;
    o_colour = view_colour(view, px, sky, a_raw, a_f, env);
#if EXTRA_VIEW_1 >= 0
    o_colour_1 = view_colour(EXTRA_VIEW_1, px, sky, a_raw, a_f, env);
#endif
#if EXTRA_VIEW_2 >= 0
    o_colour_2 = view_colour(EXTRA_VIEW_2, px, sky, a_raw, a_f, env);
#endif
#if EXTRA_VIEW_3 >= 0
    o_colour_3 = view_colour(EXTRA_VIEW_3, px, sky, a_raw, a_f, env);
#endif
}
