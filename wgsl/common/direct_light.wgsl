// The direct-light pass's entry point, shared by its two variants: the shadow-mapped one
// (direct.wgsl, PCF over the shadow map) and the traced one (direct_traced.wgsl, one segment per
// pixel through the BVH). They differ only in the visibility: the including shader defines
// `fn light_visibility(x: vec3f, n: vec3f, to_light: vec3f) -> f32` (0: shadowed … 1: lit) at
// the surface point x with normal n, and binds `direct_out`.

#include "common/light_irradiance.wgsl"

override WORKGROUP: u32 = 8;

// Radiance of each G-buffer pixel lit by the light (the `<light>` kind's sample_light).
@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(direct_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    let position = textureLoad(gbuffer_position, pixel, 0);
    if (position.w == 0.0) {
        textureStore(direct_out, pixel, vec4f(0.0));  // background: no surface, no light
        return;
    }
    let x = position.xyz;
    let n = textureLoad(gbuffer_normal, pixel, 0).xyz;
    let albedo = textureLoad(gbuffer_albedo, pixel, 0).rgb;
    let s = sample_light(light, x);
    // L = ρ/π · c·I · f(α) · max(0, n·l) / r² · V   (docs/PIPELINE.md "Radiometry")
    let irradiance = light_irradiance(light, s, n);
    var radiance = vec3f(0.0);
    if (irradiance.w > 0.0) {  // the visibility's taps only where the light reaches
        radiance = albedo / PI * irradiance.rgb * light_visibility(x, n, s.to_light);
    }
    textureStore(direct_out, pixel, vec4f(radiance, 1.0));
}
