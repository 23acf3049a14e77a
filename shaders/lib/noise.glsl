// Per-pixel noise, one home for the passes that rotate their sample pattern per pixel (Alchemy's
// spiral, VO's disk), so neighbouring pixels sample different directions and the bilateral
// filter averages the pattern away.

// Rotation φ of pixel px, radians: the SAO hash 10·((3x) XOR (y + x·y)), with the integer
// masked to 10 bits [choice] so sin/cos arguments stay below 10⁴ rad, where float32 trig is
// accurate on every driver (unmasked, 10·h reaches 10⁸ rad at 4K).
float pixel_rotation(ivec2 px) {
    int h = ((3 * px.x) ^ (px.y + px.x * px.y)) & 1023;
    return 10.0 * float(h);
}
