// Light sum: one light's contribution (direct, IL or blocked IL) added to the sum of the lights
// before it, texel by texel (passes/light_sum.py). Two textures in, a third out: a texture
// cannot be sampled and stored in one dispatch, so the sums ping-pong between two textures.
// `copy`: the first view's contribution into the first sum, and the last sum back, as compute
// writes rather than texture copies (passes/light_sum.py says why).
#include <layouts>
#include <bindings>

override WORKGROUP: u32 = 8;


@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(sum_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    let light = textureLoad(contribution, pixel, 0);
    let before = textureLoad(sum_before, pixel, 0);
    // .w is a flag (surface / valid), the same for every light: the contribution's is kept
    textureStore(sum_out, pixel, vec4f(before.rgb + light.rgb, light.w));
}

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn copy(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(sum_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    textureStore(sum_out, vec2i(id.xy), textureLoad(contribution, vec2i(id.xy), 0));
}
