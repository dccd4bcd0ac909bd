// Direct light with traced shadows (direct_shadows="traced", passes/direct_traced.py): the
// radiance of direct.wgsl, but the visibility is one segment per pixel from the lifted surface
// point to the light (the light kind's shadow_segment_end), traced through the BVH
// (structures/bvh.wgsl, group 2: the BVH's trace bindings): hard, exact shadows with no
// shadow-map resolution, bias or acne.
#include <layouts>
#include <bindings>
#include <light>
#include <structure>

override WORKGROUP: u32 = 8;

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
    let falloff = cone_falloff(light, s.cos_alpha) * s.window;  // glTF range, as direct.wgsl
    if (cos_theta > 0.0 && falloff > 0.0) {
        // the receiver lifted off its surface as for the indirect shadows (the structure's offset)
        let p0 = x + traced.extent.w * n;
        let beyond = length(x - traced.extent.xyz) + traced.beyond.x;
        let t = trace_segment(p0, shadow_segment_end(light, p0, beyond));
        if (!t.complete) {
            atomicAdd(&stats[0], 1u);
        }
        // L = ρ/π · c·I · f(α) · max(0, n·l) / r² · V   (docs/PIPELINE.md "Radiometry")
        let irradiance = light.radiant.rgb * falloff * cos_theta * s.inv_r2;
        radiance = albedo / PI * irradiance * select(1.0, 0.0, t.blocked);
    }
    textureStore(direct_out, pixel, vec4f(radiance, 1.0));
}
