// Bilateral upsampling of `lowres` at one full-res pixel: the IL upsampler's (upsample.wgsl) and
// the hybrid gather's far-field upsample-and-add (far_upsample.wgsl). The including shader declares
// `lowres` and what common/bilateral.wgsl needs.

fn bilateral_upsample(pixel: vec2i, n: vec3f, depth: f32) -> vec3f {
    let scale_i = lowres_ratio();
    let c = lowres_position(pixel, scale_i);
    let q0 = vec2i(floor(c));
    let f = c - floor(c);
    let low_max = vec2i(params.size.xy) - 1;
    var sum = vec3f(0.0);
    var weight = 0.0;
    for (var k = 0; k < 4; k++) {
        let corner = vec2i(k & 1, k >> 1u);
        let q = clamp(q0 + corner, vec2i(0), low_max);
        let b = select(1.0 - f.x, f.x, corner.x == 1) * select(1.0 - f.y, f.y, corner.y == 1);
        let w = b * similarity(q, scale_i, n, depth);
        sum += w * textureLoad(lowres, q, 0).rgb;
        weight += w;
    }
    if (weight < params.weights.z) {
        // Fallback: no bilinear neighbour resembles this pixel (a silhouette or a thin feature).
        // Take the most similar sample of the surrounding 4×4 low-res block instead, so light
        // from the other side of the discontinuity never bleeds in; if none is similar at all,
        // the pixel gets no indirect light rather than a wrong one.
        var best = 0.0;
        sum = vec3f(0.0);
        for (var dy = -1; dy <= 2; dy++) {
            for (var dx = -1; dx <= 2; dx++) {
                let q = clamp(q0 + vec2i(dx, dy), vec2i(0), low_max);
                let s = similarity(q, scale_i, n, depth);
                if (s > best) {
                    best = s;
                    sum = textureLoad(lowres, q, 0).rgb;
                }
            }
        }
        weight = 1.0;
    }
    return sum / weight;
}
