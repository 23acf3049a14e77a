// The frame test, one home for every pass that fetches a neighbour (lib/depth.glsl's pixel
// conventions). texelFetch outside the texture is undefined in GLSL, so a tap off the frame is
// skipped, never read; what a skipped tap means (unoccluded, or no weight) is each caller's.
// Written as unsigned comparisons: a negative coordinate wraps past any size, so one compare
// per axis tests both ends (it runs once per tap).

// Pixel q lies outside [0, size_px) on either axis.
bool off_frame(ivec2 q, ivec2 size_px) {
    return any(greaterThanEqual(uvec2(q), uvec2(size_px)));
}

// Coordinate q lies outside [0, length): the test along one axis, for a tap that moves along
// it only (the other coordinate is the pixel's own).
bool off_line(int q, int length) {
    return uint(q) >= uint(length);
}
