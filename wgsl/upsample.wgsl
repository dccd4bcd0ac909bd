// Bilateral upsampling of a low-res irradiance buffer, weighted by depth and normal similarity.
#include <layouts>
#include <bindings>
#include "common/bilateral.wgsl"
#include "common/bilateral_upsample.wgsl"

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
    textureStore(upsampled_out, pixel, vec4f(bilateral_upsample(pixel, n, depth), 1.0));
}
