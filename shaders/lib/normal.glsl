// Camera-space unit normals in one 32-bit word: octahedral (Meyer et al. 2010; Cigolle et al.
// 2014, "A Survey of Efficient Representations for Independent Unit Vectors") in an RG16
// UNORM target, used as a signed 16-bit format: e = (f·32767 + 32767)/65535 stores
// f ∈ [−1, 1] as the integer 32767 + 32767·f, so f = 0 and ±1 are exact and the step is
// 1/32767 ≈ 3.1e-5 (an RG16F target would round to 2⁻¹¹ ≈ 4.9e-4 near ±1). Each component
// of the decoded normal is within 6e-5 of the written one (median 1.8e-5). app/passes/gbuffer.py (oct_decode)
// decodes the same bits on the CPU.

const float OCT_SCALE = 32767.0 / 65535.0;  // f → e: e = f·OCT_SCALE + OCT_SCALE

// Unit n (finite) → the two stored values in [0, 1].
vec2 oct_encode(vec3 n) {
    vec2 p = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    if (n.z < 0.0) {
        vec2 s = vec2(p.x >= 0.0 ? 1.0 : -1.0, p.y >= 0.0 ? 1.0 : -1.0);
        p = (1.0 - abs(p.yx)) * s;
    }
    return p * OCT_SCALE + OCT_SCALE;
}

// The two stored values → the unit normal (NaN in, NaN out).
vec3 oct_decode(vec2 e) {
    vec2 f = e * (1.0 / OCT_SCALE) - 1.0;
    vec3 n = vec3(f, 1.0 - abs(f.x) - abs(f.y));
    float t = max(-n.z, 0.0);
    n.xy += vec2(n.x >= 0.0 ? -t : t, n.y >= 0.0 ? -t : t);
    return normalize(n);
}
