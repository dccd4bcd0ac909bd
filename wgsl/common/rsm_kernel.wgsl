// The smooth K×K RSM kernel (docs/PIPELINE.md "The smooth kernel"), shared by the IL and the
// blocked-IL passes so that both weigh every VPL identically.

override KERNEL_SIZE: u32 = 15;   // K, odd
override IL_MODE: u32 = 0u;


// The full-resolution pixel a low-resolution pixel samples: the one holding the low-res pixel's
// centre (for scale 2, pixel 2i+1). The upsampler uses the same mapping.
fn receiver_pixel(low: vec2u, scale: vec2f, full_size: vec2u) -> vec2i {
    let p = vec2u(floor((vec2f(low) + 0.5) * scale));
    return vec2i(min(p, full_size - 1u));
}

struct KernelAnchor {
    origin: vec2i,  // texel (0, 0) of the (K+1)×(K+1) union: t0 − (K−1)/2
    sub: vec2f,     // (stx, sty) ∈ [0,1)²: the receiver's position past t0
    valid: bool,    // false when the receiver does not project into the light's view, or its
                    // union lies wholly outside the map (then it gathers nothing)
}

// Project x into the texel space of a map_size² VPL map (the RSM or a merged level of it);
// t0 = (tx, ty) is the texel centre to its upper left.
fn kernel_anchor(clip_from_world: mat4x4f, map_size: f32, x: vec3f) -> KernelAnchor {
    var a: KernelAnchor;
    let clip = clip_from_world * vec4f(x, 1.0);
    a.valid = clip.w > 0.0;
    let ndc = clip.xy / max(clip.w, 1e-20);
    let texel = vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5) * map_size - 0.5;
    let t0 = floor(texel);
    a.sub = texel - t0;
    a.origin = vec2i(t0) - vec2i(i32(KERNEL_SIZE - 1u) / 2);
    // A union wholly off the map holds no texel: its gathers skip it at once instead of one
    // early-out load per texel (most receivers of a point light's cube face are in front of
    // its plane but outside its frustum), and the far field leaves every cluster all its flux,
    // as it would anyway
    a.valid = a.valid && all(a.origin + vec2i(i32(KERNEL_SIZE)) >= vec2i(0))
              && all(a.origin < vec2i(i32(map_size)));
    return a;
}

// Weight of column (row) i of the union: the kernels centred at t0 and t0+1 both cover inner
// columns (weight (1−s) + s = 1); column 0 only the first (1−s), column K only the second (s).
fn nine_block_weight(i: i32, s: f32) -> f32 {
    if (i == 0) {
        return 1.0 - s;
    }
    if (i == i32(KERNEL_SIZE)) {
        return s;
    }
    return 1.0;
}

fn bilinear_weight(corner: vec2i, sub: vec2f) -> f32 {
    let wx = select(1.0 - sub.x, sub.x, corner.x == 1);
    let wy = select(1.0 - sub.y, sub.y, corner.y == 1);
    return wx * wy;
}
