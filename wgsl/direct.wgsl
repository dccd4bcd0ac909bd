// Direct light: radiance of each G-buffer pixel lit by the spot/directional light, PCF-shadowed.
#include <layouts>
#include <bindings>
#include <light>

override WORKGROUP: u32 = 8;
override PCF_RADIUS: i32 = 1;  // (2r+1)² bilinear comparison taps: 3×3 by default
// false: a light over the `max_shadowed_lights` budget, lit without a shadow (its shadow map is
// never rasterised: passes/direct.py UnshadowedDirectPass binds a 1×1 stand-in). An override,
// not a uniform: Mesa 22.3 leaks a pipeline copy per dispatch on uniform-only control flow.
override SHADOWED: bool = true;


// A unit basis of the plane orthogonal to n (Duff et al. 2017, branchless).
fn tangent_basis(n: vec3f) -> mat2x3f {
    let sign = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return mat2x3f(vec3f(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
                   vec3f(b, sign + n.y * n.y * a, -n.y));
}

// Fraction of the light that reaches x, filtered over the shadow map (its own size, not the
// RSM's: passes/shadow_map.py). light.shadow = (normal offset in texels, texel side of the map,
// PCF radius, map side S); sides and radius in the units of light.rsm.z, which the light kind's
// view_scale turns into metres at x (wgsl/lights/).
fn shadow_visibility(x: vec3f, n: vec3f, to_light: vec3f) -> f32 {
    // World size of one shadow-map texel at x (it grows with distance for a perspective map).
    let to_world = view_scale(light, x);
    let texel_world = light.shadow.y * to_world;
    // Normal offset: push the lookup point off the surface by about one texel so a surface does
    // not shadow itself.
    let slope = 1.0 - max(dot(n, to_light), 0.0);
    let p = x + n * (texel_world * light.shadow.x * (0.25 + slope));
    // PCF taps on a (2r+1)² grid in the receiver's tangent plane, spanning a radius fixed in
    // world units at x: the penumbra is the same for any map size, and each tap lies on the
    // receiver's own plane, so a sloped receiver needs no more depth bias for wide kernels. A map
    // too coarse for the radius gets half a texel instead (fewer metres would alias).
    let radius = max(light.shadow.z, 0.5 * light.shadow.y) * to_world;
    let spacing = radius / f32(max(PCF_RADIUS, 1));
    let tangents = tangent_basis(n);
    var lit = 0.0;
    for (var dy = -PCF_RADIUS; dy <= PCF_RADIUS; dy++) {
        for (var dx = -PCF_RADIUS; dx <= PCF_RADIUS; dx++) {
            let tap = p + tangents * (vec2f(f32(dx), f32(dy)) * spacing);
            let clip = light.clip_from_world * vec4f(tap, 1.0);
            // behind a spot light the cone falloff is 0 anyway; outside the map nothing can
            // cast a shadow: both count as lit here
            let ndc = clip.xyz / max(clip.w, 1e-20);
            let uv = vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
            let outside = clip.w <= 0.0 || any(uv < vec2f(0.0)) || any(uv > vec2f(1.0));
            let v = textureSampleCompareLevel(shadow_map, shadow_sampler, uv, ndc.z);
            lit += select(v, 1.0, outside);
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
    let falloff = cone_falloff(light, s.cos_alpha) * s.window;
    if (cos_theta > 0.0 && falloff > 0.0) {
        // L = ρ/π · c·I · f(α) · max(0, n·l) / r² · V   (docs/PIPELINE.md "Radiometry")
        let irradiance = light.radiant.rgb * falloff * cos_theta * s.inv_r2;
        radiance = albedo / PI * irradiance;
        if (SHADOWED) {
            radiance *= shadow_visibility(x, n, s.to_light);
        }
    }
    textureStore(direct_out, pixel, vec4f(radiance, 1.0));
}
