// Bilateral upsampling of a low-res irradiance buffer, weighted by depth and normal similarity.
#include <layouts>
#include <bindings>
#include "common/bilateral.wgsl"

override WORKGROUP: u32 = 8;


@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = params.size.zw;
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    let position = textureLoad(gbuffer_position, pixel, 0);
    if (position.w == 0.0) {
        textureStore(upsampled_out, pixel, vec4f(0.0));
        return;
    }
    let n = textureLoad(gbuffer_normal, pixel, 0).xyz;
    let depth = distance(position.xyz, camera.eye.xyz);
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
    textureStore(upsampled_out, pixel, vec4f(sum / weight, 1.0));
}
