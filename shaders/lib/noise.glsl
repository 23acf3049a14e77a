// Per-pixel noise, one home for the passes that rotate their sample pattern per pixel (Alchemy's
// spiral, VO's disk, HBAO's directions), so neighbouring pixels sample different directions and
// the bilateral filter averages the pattern away; and the pattern's turn over time.

uniform int u_frame;          // the frame's index along a camera path, ≥ 0 (0: a still frame)
uniform float u_noise_step;   // Δφ, the pattern's turn per frame, rad, [0, 2π]; 0 = noise "fixed"

const float NOISE_TWO_PI = 6.28318530717958647692;

// The whole pattern's turn in this frame, rad in [0, 2π): f·Δφ (app/params.py noise, noise_step).
// 0 when the pattern is fixed to the screen, so a still frame is the talk's.
float frame_rotation() {
    return mod(float(u_frame) * u_noise_step, NOISE_TWO_PI);
}

// Rotation φ of pixel px, radians: the SAO hash 10·((3x) XOR (y + x·y)), with the integer
// masked to 10 bits [choice] so sin/cos arguments stay below 10⁴ rad, where float32 trig is
// accurate on every driver (unmasked, 10·h reaches 10⁸ rad at 4K); plus the frame's turn.
float pixel_rotation(ivec2 px) {
    int h = ((3 * px.x) ^ (px.y + px.x * px.y)) & 1023;
    return 10.0 * float(h) + frame_rotation();
}
