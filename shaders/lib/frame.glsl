// The frame test, one home for every pass that fetches a neighbour (lib/depth.glsl's pixel
// conventions). texelFetch outside the texture is undefined in GLSL, so a tap off the frame is
// skipped, never read; what a skipped tap means (unoccluded, or no weight) is each caller's.

// Pixel q lies outside [0, size_px) on either axis.
bool off_frame(ivec2 q, ivec2 size_px) {
    return any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size_px));
}
