// Bilateral weights shared by the IL upsampler and the blocked-IL blur (after Sloan et al.
// 2007). The including shader declares `camera`, `params` (with .size = low w, h, full w, h and
// .weights = normal power, depth sharpness, ...), `gbuffer_position` and `gbuffer_normal`.

// The integer ratio full / low-res size that the low-res size came from (params.size).
fn lowres_ratio() -> vec2f {
    return vec2f(ceil(vec2f(params.size.zw) / vec2f(params.size.xy) - 1e-4));
}

// Full-res pixel p's centre in low-res sample coordinates (sample q sits at q): the inverse of
// sample_pixel, so that upsampler and blur agree with where the low-res samples were taken.
fn lowres_position(p: vec2i, ratio: vec2f) -> vec2f {
    return (vec2f(p) + 0.5 - (floor(0.5 * ratio) + 0.5)) / ratio;
}

// Full-res pixel that low-res pixel q sampled (same rule as receiver_pixel in rsm_kernel.wgsl).
fn sample_pixel(q: vec2i, scale: vec2f) -> vec2i {
    let p = vec2i(floor((vec2f(q) + 0.5) * scale));
    return min(p, vec2i(params.size.zw) - 1);
}

// Similarity of the low-res sample q to the receiver (x, n, depth): Sloan et al. 2007 weigh
// neighbours by normal agreement and depth agreement; 0 for background samples.
fn similarity(q: vec2i, scale: vec2f, n: vec3f, depth: f32) -> f32 {
    let p = sample_pixel(q, scale);
    let position = textureLoad(gbuffer_position, p, 0);
    if (position.w == 0.0) {
        return 0.0;
    }
    let nq = textureLoad(gbuffer_normal, p, 0).xyz;
    let dq = distance(position.xyz, camera.eye.xyz);
    let normal_w = pow(max(dot(n, nq), 0.0), params.weights.x);
    let depth_w = max(0.0, 1.0 - abs(dq - depth) / depth * params.weights.y);
    return normal_w * depth_w;
}
