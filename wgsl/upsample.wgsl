// Bilateral upsampling of a low-res irradiance buffer, weighted by depth and normal similarity.
#include <layouts>
#include <bindings>
#include "common/bilateral.wgsl"
#include "common/bilateral_upsample.wgsl"
#include "common/bilateral_pass.wgsl"

fn filtered(pixel: vec2i, n: vec3f, depth: f32) -> vec3f {
    return bilateral_upsample(pixel, n, depth);
}

fn store_filtered(pixel: vec2i, value: vec4f) {
    textureStore(upsampled_out, pixel, value);
}
