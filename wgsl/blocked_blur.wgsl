// Blocked IL: combined bilateral blur and upsampling to full resolution. Each full-res pixel
// gathers a (2·RADIUS+1)² window of low-res samples around its position, weighted by a spatial
// Gaussian and by depth and normal similarity (the weights of upsample.wgsl, after Sloan et al.
// 2007), so the blur smooths the VPL-by-VPL steps of the blocked sum without crossing edges.
#include <layouts>
#include <bindings>
#include "common/bilateral.wgsl"
#include "common/bilateral_pass.wgsl"

// Window radius in low-res samples: 2 gives 5×5 taps, ±2σ of the default σ = 1 (BlurParams).
override RADIUS: i32 = 2;

// The blurred blocked IL at full-res pixel `pixel` (normal n, camera distance depth).
fn filtered(pixel: vec2i, n: vec3f, depth: f32) -> vec3f {
    let scale_i = lowres_ratio();
    let c = lowres_position(pixel, scale_i);
    let centre = vec2i(floor(c + 0.5));
    let low_max = vec2i(params.size.xy) - 1;
    let inv_two_sigma2 = 0.5 / (params.weights.w * params.weights.w);
    var sum = vec3f(0.0);
    var weight = 0.0;
    var best = 0.0;
    var best_value = vec3f(0.0);
    for (var dy = -RADIUS; dy <= RADIUS; dy++) {
        for (var dx = -RADIUS; dx <= RADIUS; dx++) {
            let q = centre + vec2i(dx, dy);
            if (any(q < vec2i(0)) || any(q > low_max)) {
                continue;
            }
            let s = similarity(q, scale_i, n, depth);
            let value = textureLoad(lowres, q, 0).rgb;
            let r = vec2f(q) - c;
            let w = exp(-dot(r, r) * inv_two_sigma2) * s;
            sum += w * value;
            weight += w;
            if (s > best) {
                best = s;
                best_value = value;
            }
        }
    }
    if (weight < params.weights.z) {
        // No neighbour resembles this pixel (a silhouette, a thin feature): take the most similar
        // sample of the window; none similar at all: nothing is subtracted.
        sum = best_value;
        weight = 1.0;
    }
    return sum / weight;
}

fn store_filtered(pixel: vec2i, value: vec4f) {
    textureStore(blurred_out, pixel, value);
}
