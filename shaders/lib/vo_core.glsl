// Volumetric Obscurance (Loos & Sloan, I3D 2010), line samples, as pure functions: no
// uniforms, no samplers (docs/algorithms.md §3).
//
// A sphere of radius R, centred at C_e = C + λ·R·n̂ (the normal offset), is cut into lines;
// each line sample measures how much of its chord lies behind the visible surface (solid).
// VO = Σ o_i / Σ 2h_i is the occupied fraction of the sphere.
//
// Perspective [choice]: a tap reads one pixel of the G-buffer, and what that pixel knows is
// the surface along its view ray. So each line is the chord of the sphere along the view ray
// through the tap pixel's centre (the paper's lines are parallel to the view axis; the two
// agree under an orthographic camera), and the surface crossing on it is exact.
//
// Calibration [choice]: the same chords are also cut by the tangent plane at C, which gives
// the tangent plane's own occupancy VO_p for this pixel, these taps and this λ. Then
//
//   A = clamp(1 − c·(VO − VO_p) / (1 − VO_p), 0, 1)
//
// is exactly 1 on any plane, at any tilt and distance, and for c = 1 reduces to the paper's
// A = 2·(1 − VO) for λ = 0 on a plane facing the camera (VO_p = ½).
//
// Along a ray the coordinate s is measured from an anchor point on the ray (the G-buffer
// point for a surface tap), positive away from the camera, so every difference is small.

// Pixel position S (gl_FragCoord units) of camera-space point X, X.z < 0 (lib/depth.glsl's
// position_from_z solved for S).
vec2 vo_project(vec3 X, vec2 size_px, vec4 proj_info) {
    vec2 ndc = -proj_info.xy * X.xy / X.z - proj_info.zw;
    return (ndc + 1.0) * 0.5 * size_px;
}

// One line sample. omega: unit direction of the tap pixel's view ray; anchor: a point on it
// (the G-buffer point when surface is true); Ce, R: the sphere; C, n_C: the centre pixel's
// point and unit normal (its tangent plane).
// Returns (o, o_p, 2h, invalid):
//   o      chord length behind the surface (0 where the tap sees sky: nothing is there),
//   o_p    chord length below the tangent plane at C,
//   2h     the chord length (0 when the ray misses the sphere: the tap then counts nowhere),
//   invalid 1 when the surface lies in front of the whole chord (an occluder outside the
//          sphere, between it and the camera: the cause of haloes), else 0.
vec4 vo_line(vec3 omega, vec3 anchor, bool surface, vec3 Ce, float R, vec3 C, vec3 n_C) {
    vec3 w = Ce - anchor;
    float along = dot(omega, w);      // s of the chord's midpoint
    vec3 perp = cross(w, omega);      // |perp| = distance from Ce to the ray
    float h2 = R * R - dot(perp, perp);
    if (!(h2 > 0.0)) {
        return vec4(0.0);
    }
    float h = sqrt(h2);
    float s_near = along - h;
    float s_far = along + h;
    // Tangent plane at C: solid where n̂·(anchor + s·ω − C) < 0, i.e. s·a < b.
    float a = dot(n_C, omega);
    float b = dot(n_C, C - anchor);
    float o_p;
    if (a < 0.0) {
        o_p = clamp(s_far - b / a, 0.0, 2.0 * h);   // solid beyond s = b/a
    } else if (a > 0.0) {
        o_p = clamp(b / a - s_near, 0.0, 2.0 * h);  // solid before s = b/a
    } else {
        o_p = b > 0.0 ? 2.0 * h : 0.0;
    }
    float o = surface ? clamp(s_far, 0.0, 2.0 * h) : 0.0;  // the surface is at s = 0
    float invalid = (surface && s_near > R) ? 1.0 : 0.0;
    return vec4(o, o_p, 2.0 * h, invalid);
}

// A from the sums of o, o_p and 2h over all taps and the contrast c [choice: the paper has
// none; c = 1 is its mapping]: A = 1 − c·(VO − VO_p)/(1 − VO_p), finite and in [0, 1].
float vo_resolve(float occupied, float occupied_plane, float total, float contrast) {
    float free_plane = total - occupied_plane;
    if (!(free_plane > 1e-6 * total)) {
        return 1.0;  // no chord, or the tangent plane fills them all: nothing to measure
    }
    float A = 1.0 - contrast * (occupied - occupied_plane) / free_plane;
    return A > 0.0 ? min(A, 1.0) : 0.0;  // NaN, were it ever to arise, gives 0
}
