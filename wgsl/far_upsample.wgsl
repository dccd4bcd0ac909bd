// Hybrid gather, last step: the full-res IL = the near field (already upsampled from ½ res) +
// the far field, bilaterally upsampled from ¼ res (it is smooth: every coarse VPL is far or dim).
#include <layouts>
#include <bindings>
#include "common/bilateral.wgsl"
#include "common/bilateral_upsample.wgsl"
#include "common/bilateral_pass.wgsl"

fn filtered(pixel: vec2i, n: vec3f, depth: f32) -> vec3f {
    let far = bilateral_upsample(pixel, n, depth);
    return textureLoad(near_field, pixel, 0).rgb + far;
}

fn store_filtered(pixel: vec2i, value: vec4f) {
    textureStore(upsampled_out, pixel, value);
}
