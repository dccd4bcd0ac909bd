// Direct light: radiance of each G-buffer pixel lit by the spot/directional light, PCF-shadowed.
#include <layouts>
#include <bindings>
#include <light>

override WORKGROUP: u32 = 8;
override PCF_RADIUS: i32 = 1;  // (2r+1)² bilinear comparison taps: 3×3 by default


// Fraction of the light that reaches x, filtered over neighbouring shadow-map texels.
fn shadow_visibility(x: vec3f, n: vec3f, to_light: vec3f) -> f32 {
    let resolution = light.rsm.x;
    // Normal offset: push the lookup point off the surface by about one shadow-map texel's world
    // size (which grows with distance for a perspective map) so a surface does not shadow itself.
    // (shadow_texel_world: the light kind's, wgsl/lights/)
    let texel_world = shadow_texel_world(light, x);
    let slope = 1.0 - max(dot(n, to_light), 0.0);
    let p = x + n * (texel_world * light.shadow.x * (0.25 + slope));
    let clip = light.clip_from_world * vec4f(p, 1.0);
    if (clip.w <= 0.0) {
        return 0.0;  // behind a spot light: the cone falloff is 0 there anyway
    }
    let ndc = clip.xyz / clip.w;
    let uv = vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    if (any(uv < vec2f(0.0)) || any(uv > vec2f(1.0))) {
        return 1.0;  // outside the map: nothing there can cast a shadow
    }
    let depth = ndc.z - light.shadow.y;
    var lit = 0.0;
    for (var dy = -PCF_RADIUS; dy <= PCF_RADIUS; dy++) {
        for (var dx = -PCF_RADIUS; dx <= PCF_RADIUS; dx++) {
            let offset = vec2f(f32(dx), f32(dy)) * light.shadow.z / resolution;
            lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + offset, depth);
        }
    }
    let taps = f32((2 * PCF_RADIUS + 1) * (2 * PCF_RADIUS + 1));
    return lit / taps;
}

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
    let falloff = cone_falloff(light, s.cos_alpha);
    if (cos_theta > 0.0 && falloff > 0.0) {
        // L = ρ/π · c·I · f(α) · max(0, n·l) / r² · V   (docs/PIPELINE.md "Radiometry")
        let irradiance = light.radiant.rgb * falloff * cos_theta * s.inv_r2;
        radiance = albedo / PI * irradiance * shadow_visibility(x, n, s.to_light);
    }
    textureStore(direct_out, pixel, vec4f(radiance, 1.0));
}
