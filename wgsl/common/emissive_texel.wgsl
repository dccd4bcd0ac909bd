// The G-buffer's emissive texel (r32uint, scenes with an emissive texture only): the linear
// texel of the emissive texture, each channel sRGB-encoded with the exact IEC 61966-2-1 curve
// into 10 bits (bits 0-9 r, 10-19 g, 20-29 b). Four times finer than the 8-bit sRGB texture it
// was sampled from: the round trip is within half a 10-bit step, ≤ 2.4·(0.5/1023)/(s + 0.055)
// relative on the power segment (0.5 % at s = 0.2, 0.15 % at s = 0.8) and (0.5/1023)/s on the
// linear one (s ≤ 0.04045: 2 % at s = 0.024; tests/test_emissive.py). An rgba8unorm-srgb
// target of the same 4 bytes would round filtered texels to 8-bit sRGB steps (4× coarser);
// rgba16float would be 0.05 % but 8 bytes a pixel.

fn linear_to_srgb(c: vec3f) -> vec3f {
    let x = clamp(c, vec3f(0.0), vec3f(1.0));
    return select(1.055 * pow(x, vec3f(1.0 / 2.4)) - 0.055, 12.92 * x, x <= vec3f(0.0031308));
}

fn srgb_to_linear(s: vec3f) -> vec3f {
    return select(pow((s + 0.055) / 1.055, vec3f(2.4)), s / 12.92, s <= vec3f(0.04045));
}

fn pack_emissive_texel(linear: vec3f) -> u32 {
    let q = vec3u(round(linear_to_srgb(linear) * 1023.0));
    return q.x | (q.y << 10u) | (q.z << 20u);
}

fn unpack_emissive_texel(bits: u32) -> vec3f {
    let q = vec3u(bits & 1023u, (bits >> 10u) & 1023u, (bits >> 20u) & 1023u);
    return srgb_to_linear(vec3f(q) / 1023.0);
}
