// The direct-light pass's entry point, shared by its two variants: the shadow-mapped one
// (direct.wgsl, PCF over the shadow map) and the traced one (direct_traced.wgsl, one segment per
// pixel through the BVH). They differ only in the visibility: the including shader defines
// `fn light_visibility(x: vec3f, n: vec3f, to_light: vec3f) -> f32` (0: shadowed … 1: lit) at
// the surface point x with normal n, and binds `direct_out`.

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
    let cos_theta = max(dot(n, s.to_light), 0.0);
    var radiance = vec3f(0.0);
    let falloff = cone_falloff(light, s.cos_alpha) * s.window;  // s.window: the glTF range
    if (cos_theta > 0.0 && falloff > 0.0) {
        // L = ρ/π · c·I · f(α) · max(0, n·l) / r² · V   (docs/PIPELINE.md "Radiometry")
        let irradiance = light.radiant.rgb * falloff * cos_theta * s.inv_r2;
        radiance = albedo / PI * irradiance * light_visibility(x, n, s.to_light);
    }
    textureStore(direct_out, pixel, vec4f(radiance, 1.0));
}
