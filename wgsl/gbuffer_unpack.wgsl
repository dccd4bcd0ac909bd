// G-buffer unpack: the raster's packed texel → world position, normal and albedo (rgba32float).
#include <layouts>
#include <bindings>
#include "common/gbuffer_packing.wgsl"

override WORKGROUP: u32 = 8;

// `depth`: cleared to 1 and written where a surface was drawn: the packed target is not cleared
// (a clear cost as much as the drawing on the H100), so its texels elsewhere are stale. It is
// bound as an unfilterable-float texture, not texture_depth_2d: wgpu's GL backend cannot
// translate textureLoad from a depth texture to GLSL (gpu/backend_probe.py).

// Unit direction from the eye through the centre of pixel p: where the rasteriser sampled.
fn pixel_ray(p: vec2u) -> vec3f {
    let uv = (vec2f(p) + 0.5) * camera.viewport.zw;
    let ndc = vec2f(2.0 * uv.x - 1.0, 1.0 - 2.0 * uv.y);
    return normalize(camera.ray_forward.xyz + ndc.x * camera.ray_right.xyz + ndc.y * camera.ray_up.xyz);
}

@compute @workgroup_size(WORKGROUP, WORKGROUP, 1)
fn main(@builtin(global_invocation_id) id: vec3u) {
    if (id.x >= u32(camera.viewport.x) || id.y >= u32(camera.viewport.y)) {
        return;
    }
    let p = vec2i(id.xy);
    // The depth test is "less" against the cleared 1.0: below 1 exactly where a surface was drawn.
    if (textureLoad(depth, p, 0).x >= 1.0) {
        // w = 0 marks "no surface", which every later pass checks
        textureStore(position_out, p, vec4f(0.0));
        textureStore(normal_out, p, vec4f(0.0));
        textureStore(albedo_out, p, vec4f(0.0));
        return;
    }
    let texel = textureLoad(packed, p, 0);
    let x = camera.eye.xyz + gbuffer_ray_distance(texel) * pixel_ray(id.xy);
    textureStore(position_out, p, vec4f(x, 1.0));
    textureStore(normal_out, p, vec4f(gbuffer_normal(texel), 0.0));
    textureStore(albedo_out, p, vec4f(gbuffer_albedo(texel), 1.0));
}
